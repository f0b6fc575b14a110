"""The cable-gallop command line: precompute, margin, sweep and calibrate outputs agree
with the library, and user mistakes give one error line and exit status 2."""

import json
import math
import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from cable_gallop_ros import aero_file, cli, config, model_file

REPO_ROOT = Path(__file__).resolve().parent.parent
SEED_CABLE = REPO_ROOT / "config" / "cables" / "seed_2c.yaml"
SEED_AERO = REPO_ROOT / "config" / "aero" / "seed_2c.yaml"
ERROR_PREFIX = "cable-gallop: error:"


def run_cli(*args, cwd=None) -> subprocess.CompletedProcess:
    """The CLI as a separate process (as `cable-gallop ARGS`)."""
    return subprocess.run(
        [sys.executable, "-m", "cable_gallop_ros.cli", *map(str, args)],
        capture_output=True, text=True, cwd=cwd, timeout=120, check=False,
    )


def run_json(capsys, *args) -> dict:
    """The CLI in process with --json; returns the parsed object."""
    status = cli.main([*map(str, args), "--json"])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    return json.loads(captured.out)


@pytest.fixture(scope="module")
def precomputed(tmp_path_factory):
    """`precompute --json` run once: (model path, parsed summary)."""
    path = tmp_path_factory.mktemp("cli") / "seed_2c.model.json"
    result = run_cli("precompute", SEED_CABLE, "-o", path, "--json")
    assert result.returncode == 0, result.stderr
    return path, json.loads(result.stdout)


@pytest.fixture(scope="module")
def model_path(precomputed) -> Path:
    return precomputed[0]


@pytest.fixture(scope="module")
def loaded(model_path):
    return model_file.load_model(model_path)


@pytest.fixture(scope="module")
def _seed_cli_config():
    return config.load_cable(SEED_CABLE)


# ---------------------------------------------------------------------------
# precompute


def test_module_entry_point_prints_help():
    result = run_cli("--help")
    assert result.returncode == 0
    for command in ("precompute", "margin", "sweep", "calibrate"):
        assert command in result.stdout


def test_precompute_writes_a_loadable_model_file(precomputed, loaded):
    path, summary = precomputed
    assert path.is_file()
    assert summary["model_file"] == str(path)
    assert loaded.model_id == summary["model_id"]
    assert loaded.cable_name == "seed_2c"


def test_precompute_json_has_documented_keys(precomputed):
    summary = precomputed[1]
    assert {"H", "c", "sag", "gamma"} <= set(summary["static"])
    assert set(summary["frequencies"]) == {"v1", "v2", "w1", "w2"}
    cases = summary["critical_speeds"]
    assert isinstance(cases, list) and cases
    for case in cases:
        assert set(case) == {"modes", "V_cr", "unstable_windows", "coefficient_set"}
        assert isinstance(case["modes"], list)
        assert isinstance(case["V_cr"], float) or case["V_cr"] == "inf"
        if case["V_cr"] != "inf":  # the onset is the lower edge of the first window
            assert case["unstable_windows"][0][0] == case["V_cr"]
    design = summary["design_point"]
    assert design["coefficient_set"] == "seed_2c_calibrated"
    assert design["unstable_windows"][0][0] == pytest.approx(15.7, abs=1e-3)
    table = summary["direction_table"]
    assert set(table) == {"nodes", "double_nodes", "max_step_deg", "tolerance",
                          "relative_tolerance", "assessed_fraction", "set_fractions",
                          "least_V_cr", "least_V_cr_theta_reduced_deg",
                          "least_V_cr_directions_deg"}
    assert table["assessed_fraction"] == pytest.approx(1.0)  # the generic set: every wind
    assert sum(table["set_fractions"].values()) == pytest.approx(1.0)
    assert summary["coefficient_sets"] == ["seed_2c_calibrated", "smooth_cylinder"]


def test_precompute_json_numbers_equal_the_saved_model(precomputed, loaded):
    summary = precomputed[1]
    assert summary["static"] == loaded.static
    assert summary["frequencies"] == {
        label: loaded.modes[label]["frequency"] for label in ("v1", "v2", "w1", "w2")
    }
    assert summary["critical_speeds"] == loaded.design_point["cases"]
    assert summary["model_modes"] == list(loaded.galerkin.labels)


def test_precompute_json_numbers_equal_an_in_memory_build(precomputed, seed_model,
                                                          _seed_cli_config):
    summary = precomputed[1]
    for key in ("H", "c", "sag", "gamma", "tau_min", "tau_max", "kappa_min", "kappa_max"):
        assert summary["static"][key] == pytest.approx(seed_model.static[key], rel=1e-12), key
    for label, value in summary["frequencies"].items():
        assert value == pytest.approx(seed_model.modes[label]["frequency"], rel=1e-12)
    expected = seed_model.design_point["cases"]
    assert [c["modes"] for c in summary["critical_speeds"]] == [c["modes"] for c in expected]
    for got, want in zip(summary["critical_speeds"], expected):
        if want["V_cr"] == "inf":  # stable to the search limit
            assert got["V_cr"] == "inf"
        else:
            assert got["V_cr"] == pytest.approx(want["V_cr"], rel=1e-12)
    # The report cases are the ones the cable file asks for.
    assert [tuple(c["modes"]) for c in expected] == list(
        _seed_cli_config.settings.report_cases
    )
    assert summary["scruton_number"] == pytest.approx(_seed_cli_config.scruton_number)


def test_precompute_text_report_lists_static_frequencies_and_critical_speeds(tmp_path,
                                                                             capsys):
    path = tmp_path / "m.json"
    assert cli.main(["precompute", str(SEED_CABLE), "-o", str(path)]) == 0
    out = capsys.readouterr().out
    model = model_file.load_model(path)
    st = model.static
    assert f"H = {st['H'] / 1e3:.2f} kN" in out
    assert f"c = {st['c']:.5f}" in out
    assert f"sag = {st['sag']:.3f} m" in out
    assert f"gamma = {st['gamma']:.5f}" in out
    assert f"tau in [{st['tau_min']:.4e}, {st['tau_max']:.4e}]" in out
    assert f"kappa in [{st['kappa_min']:.4f}, {st['kappa_max']:.4f}]" in out
    for label in ("v1", "v2", "w1", "w2"):
        assert f"{label} {model.modes[label]['frequency']:.4f}" in out
    assert "V_cr" in out
    cases = model.design_point["cases"]
    assert cases
    for case in cases:
        name = "+".join(case["modes"])
        value = "none below limit" if case["V_cr"] == "inf" else f"{case['V_cr']:.3f}"
        pattern = rf"^\s+{re.escape(name)}\s+{re.escape(value)}\s*$"
        assert re.search(pattern, out, re.MULTILINE), name


# ---------------------------------------------------------------------------
# margin

MARGIN_KEYS = {"theta_deg", "alpha_deg", "beta_deg", "V_cr", "margin", "utilization",
               "damping_ratio", "assessed"}


@pytest.mark.parametrize("speed", [0.0, 10.0, 15.0, 20.0])
def test_margin_json_is_critical_speed_minus_wind_speed(model_path, capsys, speed):
    out = run_json(capsys, "margin", model_path, "--speed", speed, "--theta", 45)
    assert MARGIN_KEYS <= set(out)
    assert out["assessed"] is True
    assert out["V_cr"] > 0.0
    assert out["margin"] == pytest.approx(out["V_cr"] - speed, rel=1e-12, abs=1e-12)
    assert out["utilization"] == pytest.approx(speed / out["V_cr"], rel=1e-12, abs=1e-15)
    assert isinstance(out["damping_ratio"], float)


def test_margin_at_theta_45_has_paper_angles(model_path, capsys):
    out = run_json(capsys, "margin", model_path, "--speed", 10, "--theta", 45)
    assert out["theta_deg"] == pytest.approx(45.0, abs=1e-9)
    assert out["beta_deg"] == pytest.approx(30.0, abs=1e-9)
    assert out["alpha_deg"] == pytest.approx(35.26, abs=0.005)
    # alpha = atan(tan(theta) sin(phi)) with phi = 45 deg
    assert out["alpha_deg"] == pytest.approx(math.degrees(math.atan(math.sin(math.pi / 4))))


def test_margin_direction_45_equals_theta_45_for_bearing_90(model_path, loaded, capsys):
    assert math.degrees(loaded.chord_bearing) == pytest.approx(90.0)
    by_theta = run_json(capsys, "margin", model_path, "--speed", 12, "--theta", 45)
    by_direction = run_json(capsys, "margin", model_path, "--speed", 12, "--direction", 45)
    assert by_direction == by_theta


@pytest.mark.parametrize("theta", [44.3, 47.25, 133.0, 226.1, 310.0])
def test_margin_direction_is_theta_plus_bearing_minus_90(model_path, loaded, capsys, theta):
    bearing = math.degrees(loaded.chord_bearing)
    direction = (theta + bearing - 90.0) % 360.0
    by_theta = run_json(capsys, "margin", model_path, "--speed", 8, "--theta", theta)
    by_direction = run_json(capsys, "margin", model_path, "--speed", 8, "--direction",
                            direction)
    assert by_direction["theta_deg"] == pytest.approx(theta, abs=1e-9)
    assert by_direction["direction_deg"] == pytest.approx(direction, abs=1e-9)
    assert by_direction["assessed"] == by_theta["assessed"]
    for key in ("alpha_deg", "beta_deg", "V_cr", "margin", "utilization", "damping_ratio"):
        if by_theta[key] is None:
            assert by_direction[key] is None, key
        else:
            assert by_direction[key] == pytest.approx(by_theta[key], rel=1e-9, abs=1e-12), key


@pytest.fixture(scope="module")
def seed_only_path(seed_only_model, tmp_path_factory) -> Path:
    """A model with the calibrated coefficient set alone: most directions unassessed."""
    path = tmp_path_factory.mktemp("seed_only") / "seed_only.model.json"
    model_file.save_model(seed_only_model, path)
    return path


def test_margin_outside_aero_validity_is_not_assessed(seed_only_path, capsys):
    model_path = seed_only_path
    out = run_json(capsys, "margin", model_path, "--speed", 10, "--direction", 0)
    assert out["assessed"] is False
    assert out["V_cr"] is None
    assert out["margin"] is None
    assert out["utilization"] is None
    assert "not assessed" in out["reason"]
    assert out["coefficient_set"] == "" and out["unstable_windows"] == []
    assert cli.main(["margin", str(model_path), "--speed", "10", "--direction", "0"]) == 0
    assert "not assessed" in capsys.readouterr().out


def test_margin_text_report_shows_critical_speed(model_path, capsys):
    out = run_json(capsys, "margin", model_path, "--speed", 10, "--theta", 45)
    assert cli.main(["margin", str(model_path), "--speed", "10", "--theta", "45"]) == 0
    text = capsys.readouterr().out
    assert f"V_cr = {out['V_cr']:.3f} m/s" in text
    assert f"margin = {out['margin']:.3f} m/s" in text


# ---------------------------------------------------------------------------
# sweep


def test_sweep_largest_real_part_changes_sign_at_critical_speed(model_path, capsys):
    out = run_json(capsys, "sweep", model_path, "--theta", 45, "--speeds", "14:17:0.5")
    speeds = np.array(out["speeds"])
    np.testing.assert_allclose(speeds, np.arange(14.0, 17.01, 0.5))
    real = np.array(out["real_parts"])
    assert real.shape[0] == len(speeds)
    assert real.shape[1] == 2 * len(out["modes"])
    v_cr = out["V_cr"]
    assert speeds[0] < v_cr < speeds[-1]
    largest = real.max(axis=1)
    assert np.all(largest[speeds < v_cr] < 0.0)
    assert np.all(largest[speeds > v_cr] > 0.0)


def test_sweep_critical_speed_equals_margin_at_table_node(model_path, loaded, capsys):
    # theta = 45 deg is a node of the adaptive table (its initial grid is whole degrees),
    # where the table holds the same onset the sweep computes directly.
    assert np.any(np.abs(np.degrees(loaded.table.theta_reduced) - 45.0) < 1e-12)
    sweep = run_json(capsys, "sweep", model_path, "--theta", 45, "--speeds", "14:17:0.5")
    margin = run_json(capsys, "margin", model_path, "--speed", 10, "--theta", 45)
    assert sweep["modes"] == list(loaded.galerkin.labels)
    assert sweep["V_cr"] == pytest.approx(margin["V_cr"], abs=1e-6)
    assert sweep["beta_deg"] == pytest.approx(margin["beta_deg"], abs=1e-12)


def test_sweep_mode_subset_reproduces_design_point_case(model_path, loaded, capsys):
    cases = {tuple(c["modes"]): c["V_cr"] for c in loaded.design_point["cases"]}
    assert loaded.design_point["theta_deg"] == 45.0
    for modes in (("v1",), ("v1", "w2")):
        out = run_json(capsys, "sweep", model_path, "--theta", 45, "--speeds", "10:20:5",
                       "--modes", ",".join(modes))
        assert out["modes"] == list(modes)
        assert out["V_cr"] == pytest.approx(cases[modes], abs=1e-6)


def test_sweep_reports_the_critical_mode_shape_of_the_resonant_pair(model_path, loaded,
                                                                   capsys):
    out = run_json(capsys, "sweep", model_path, "--theta", 45, "--speeds", "15:16:0.5",
                   "--modes", "v1,w2")
    mode = out["critical_mode"]
    q = {k: complex(*v) for k, v in mode["amplitudes"].items()}
    assert sum(abs(x) ** 2 for x in q.values()) == pytest.approx(1.0)
    assert abs(mode["eigenvalue"][0]) < 1e-9 * abs(mode["eigenvalue"][1])
    assert mode["out_of_plane_share"] == pytest.approx(abs(q["w2"]) ** 2)
    # v(s), w(s) are the modal sums over the model file's shapes (Fig. 3c data).
    v = np.array(mode["v_real"]) + 1j * np.array(mode["v_imag"])
    w = np.array(mode["w_real"]) + 1j * np.array(mode["w_imag"])
    np.testing.assert_allclose(v, q["v1"] * np.array(loaded.modes["v1"]["shape"]), atol=1e-12)
    np.testing.assert_allclose(w, q["w2"] * np.array(loaded.modes["w2"]["shape"]), atol=1e-12)
    # The shipped coefficient set couples the pair (Fig. 3c): both parts are large.
    assert 0.2 < mode["out_of_plane_share"] < 0.8


def test_sweep_outside_aero_validity_is_an_error(seed_only_path):
    result = run_cli("sweep", seed_only_path, "--theta", 0, "--speeds", "1:2:1")
    assert result.returncode == 2
    assert result.stderr.startswith(ERROR_PREFIX)
    assert "not assessed" in result.stderr


# ---------------------------------------------------------------------------
# calibrate


def test_calibrate_provenance_command_reproduces_shipped_coefficients(tmp_path):
    shipped = yaml.safe_load(SEED_AERO.read_text(encoding="utf-8"))
    argv = shlex.split(shipped["provenance"]["command"])
    assert argv[0] == "cable-gallop" and argv[1] == "calibrate"
    k = argv.index("-o")
    output = tmp_path / "calibrated.yaml"
    argv[k + 1] = str(output)
    result = run_cli(*argv[1:], cwd=REPO_ROOT)
    assert result.returncode == 0, result.stderr
    written = yaml.safe_load(output.read_text(encoding="utf-8"))
    for key in ("cd", "cl", "beta_deg", "valid_beta_deg"):
        np.testing.assert_allclose(written[key], shipped[key], rtol=0.0, atol=1e-9,
                                   err_msg=key)
    assert written["name"] == shipped["name"]
    # The written file is a valid coefficient set.
    aero = aero_file.load_aero(output)
    np.testing.assert_allclose(aero.drag, shipped["cd"], rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(aero.lift, shipped["cl"], rtol=0.0, atol=1e-9)


# ---------------------------------------------------------------------------
# user errors


@pytest.fixture(scope="module")
def bad_model_path(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("bad") / "garbage.json"
    path.write_bytes(b"\x80\x04garbage, not a model\n")
    return path


USER_ERRORS = [
    # (id, argv with {model}/{bad}/{tmp} placeholders, text expected in the message)
    ("missing-cable-file", ["precompute", "{tmp}/absent.yaml", "-o", "{tmp}/m.json"],
     "not found"),
    ("bad-model-file", ["margin", "{bad}", "--speed", "10", "--theta", "45"],
     "not a cable_gallop_ros model file"),
    ("missing-model-file", ["margin", "{tmp}/absent.json", "--speed", "10", "--theta", "45"],
     "not found"),
    ("negative-speed", ["margin", "{model}", "--speed", "-1", "--theta", "45"], "--speed"),
    ("nan-speed", ["margin", "{model}", "--speed", "nan", "--theta", "45"], "--speed"),
    ("inf-speed", ["margin", "{model}", "--speed", "inf", "--theta", "45"], "--speed"),
    ("theta-and-direction",
     ["margin", "{model}", "--speed", "10", "--theta", "45", "--direction", "45"],
     "not both"),
    ("no-direction", ["margin", "{model}", "--speed", "10"], "--direction"),
    ("nan-theta", ["margin", "{model}", "--speed", "10", "--theta", "nan"], "--theta"),
    ("speeds-two-parts", ["sweep", "{model}", "--theta", "45", "--speeds", "14:17"],
     "--speeds"),
    ("speeds-not-numbers", ["sweep", "{model}", "--theta", "45", "--speeds", "a:b:c"],
     "--speeds"),
    ("speeds-reversed", ["sweep", "{model}", "--theta", "45", "--speeds", "17:14:0.5"],
     "--speeds"),
    ("speeds-zero-step", ["sweep", "{model}", "--theta", "45", "--speeds", "14:17:0"],
     "--speeds"),
    ("sweep-unknown-mode",
     ["sweep", "{model}", "--theta", "45", "--speeds", "14:17:0.5", "--modes", "v1,x3"],
     "unknown mode label 'x3'"),
    ("sweep-mode-not-in-model",
     ["sweep", "{model}", "--theta", "45", "--speeds", "14:17:0.5", "--modes", "v3"],
     "not in this model"),
    ("precompute-unknown-mode",
     ["precompute", str(SEED_CABLE), "-o", "{tmp}/m.json", "--modes", "x1"],
     "unknown mode label 'x1'"),
    ("calibrate-unknowns-targets",
     ["calibrate", str(SEED_CABLE), "--theta", "45", "--fix", "cd=0.3",
      "--solve", "cl,cd_slope,cl_slope", "--target", "v1=16.1"],
     "unknowns"),
    ("calibrate-unknown-coefficient",
     ["calibrate", str(SEED_CABLE), "--theta", "45", "--solve", "cm", "--target", "v1=16"],
     "unknown coefficient 'cm'"),
]


@pytest.mark.parametrize(
    ("argv", "expected"),
    [case[1:] for case in USER_ERRORS],
    ids=[case[0] for case in USER_ERRORS],
)
def test_user_error_prints_one_line_and_exits_2(model_path, bad_model_path, tmp_path,
                                               argv, expected):
    args = [a.format(model=model_path, bad=bad_model_path, tmp=tmp_path) for a in argv]
    result = run_cli(*args)
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(ERROR_PREFIX)
    assert expected in lines[0]
    assert not (tmp_path / "m.json").exists()


def test_user_error_in_process_returns_2_with_message(model_path, capsys):
    assert cli.main(["margin", str(model_path), "--speed", "-3", "--theta", "45"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.startswith(ERROR_PREFIX)
    assert captured.err.count("\n") == 1


def test_unparsable_number_prints_one_error_line(model_path):
    result = run_cli("margin", model_path, "--speed", "abc", "--theta", "45")
    assert result.returncode == 2
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(ERROR_PREFIX)


def seed_cable_text() -> str:
    """The seed cable file with its coefficient sets named by absolute paths (seed only)."""
    text = SEED_CABLE.read_text(encoding="utf-8")
    return text[:text.index("aero:")] + f"aero: {SEED_AERO}\n" + text[text.index("model:"):]


def test_report_cases_not_a_list_is_a_user_error(tmp_path):
    text = seed_cable_text()
    text = text[: text.index("  report_cases:")] + "  report_cases: 5\n"
    cable = tmp_path / "cable.yaml"
    cable.write_text(text, encoding="utf-8")
    result = run_cli("precompute", cable, "-o", tmp_path / "m.json")
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    assert result.stderr.startswith(ERROR_PREFIX) and "report_cases" in result.stderr


# ---------------------------------------------------------------------------
# Bugs found in the shell review, each kept fixed


@pytest.fixture(scope="module")
def bearing_4_model(tmp_path_factory):
    """The seed stay turned to a chord bearing of 4 deg (coarse table: angles only)."""
    folder = tmp_path_factory.mktemp("bearing4")
    text = seed_cable_text().replace("chord_bearing_deg: 90.0", "chord_bearing_deg: 4.0")
    cable = folder / "bearing4.yaml"
    cable.write_text(text, encoding="utf-8")
    path = folder / "bearing4.model.json"
    assert cli.main(["precompute", str(cable), "-o", str(path)]) == 0
    return path


def test_theta_a_hair_below_zero_is_theta_zero(model_path, capsys):
    out = run_json(capsys, "margin", model_path, "--theta=-1e-20", "--speed", "10")
    assert out["theta_deg"] == 0.0


def test_negative_direction_equals_its_positive_turn(bearing_4_model, capsys):
    negative = run_json(capsys, "margin", bearing_4_model, "--direction", "-86", "--speed", "10")
    positive = run_json(capsys, "margin", bearing_4_model, "--direction", "274", "--speed", "10")
    assert negative["theta_deg"] == positive["theta_deg"] == 0.0
    assert negative == positive


def test_sweep_json_into_a_closed_pipe_ends_quietly(model_path):
    command = (f"{sys.executable} -m cable_gallop_ros.cli sweep {model_path} --theta 45 "
               "--speeds 0:40:0.01 --json | head -n 1")
    result = subprocess.run(["bash", "-o", "pipefail", "-c", command], capture_output=True,
                            text=True, timeout=120, check=False)
    assert result.stdout.strip() == "{"
    assert result.stderr == ""  # no "error: [Errno 32] Broken pipe", no traceback


def test_replay_set_with_a_bad_value_names_the_parameter(model_path):
    result = run_cli("replay", REPO_ROOT / "bags" / "faults.mcap", "--model", model_path,
                     "--set", "window=abc")
    assert result.returncode == 2
    (line,) = result.stderr.splitlines()
    assert line.startswith(ERROR_PREFIX) and "window" in line and "'abc'" in line


def test_replay_set_refuses_what_the_node_refuses(model_path):
    for item in ("warn_utilization=0.995", "max_skew=0.0005", "hysteresis=0.6",
                 "no_such=1"):
        result = run_cli("replay", REPO_ROOT / "bags" / "faults.mcap", "--model", model_path,
                         "--set", item)
        assert result.returncode == 2, item
        assert item.split("=")[0] in result.stderr, result.stderr


@pytest.mark.parametrize(("stays_text", "words"), [
    ("    stay_names: [[a, b]]\n", "stay_names"),  # a nested list: was a TypeError
    ("    stay_names: [north]\n", "stays.north"),  # a stay without its block: a KeyError
])
def test_replay_params_with_broken_stays_is_one_line(tmp_path, stays_text, words):
    params = tmp_path / "p.yaml"
    params.write_text("gallop_monitor:\n  ros__parameters:\n" + stays_text, encoding="utf-8")
    result = run_cli("replay", REPO_ROOT / "bags" / "faults.mcap", "--params", params)
    assert result.returncode == 2, result.stderr
    (line,) = result.stderr.splitlines()
    assert line.startswith(ERROR_PREFIX) and words in line and "Traceback" not in line


def test_precompute_with_no_direction_assessed_reports_none_instead_of_crashing(tmp_path,
                                                                               capsys):
    # At 89 deg inclination the calibrated set (beta 27-33 deg) holds nowhere: the least
    # V_cr is None, whose formatting crashed after the model was written.
    text = SEED_CABLE.read_text(encoding="utf-8").replace(
        "chord_inclination_deg: 45.0", "chord_inclination_deg: 89.0").replace(
        "../aero/", f"{REPO_ROOT / 'config' / 'aero'}/")
    cable = tmp_path / "steep.yaml"
    cable.write_text(text, encoding="utf-8")
    out = tmp_path / "steep.model.json"
    assert cli.main(["precompute", str(cable), "--aero", str(SEED_AERO), "-o", str(out)]) == 0
    report = capsys.readouterr().out
    assert "0.0% of the circle assessed" in report and "least V_cr none" in report
    assert model_file.load_model(out).cable_name


def test_an_internal_error_is_not_dressed_up_as_a_user_error(monkeypatch, model_path):
    """A bug (here a ValueError from inside a command) keeps its traceback: main() does
    not catch it, so the interpreter prints it and exits with status 1."""
    from cable_gallop_ros.cli import model_commands

    def broken(args):
        raise ValueError("an internal bug")

    monkeypatch.setattr(model_commands, "cmd_margin", broken)
    with pytest.raises(ValueError, match="an internal bug"):
        cli.main(["margin", str(model_path), "--speed", "10", "--theta", "45"])
    # The same through the installed entry point, in its own process: status 1 and the
    # traceback, not the one-line user-error format.
    script = ("import sys\nfrom cable_gallop_ros.cli import model_commands\n"
              "def broken(args):\n    raise ValueError('an internal bug')\n"
              "model_commands.cmd_margin = broken\n"
              "from importlib.metadata import entry_points\n"
              "(main,) = [e for e in entry_points(group='console_scripts')"
              " if e.name == 'cable-gallop']\n"
              "sys.exit(main.load()())\n")
    result = subprocess.run([sys.executable, "-c", script, "margin", str(model_path),
                             "--speed", "10", "--theta", "45"], capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 1
    assert "Traceback" in result.stderr and "ValueError: an internal bug" in result.stderr
    assert ERROR_PREFIX not in result.stderr


@pytest.mark.parametrize("argv, words", [
    (["demo", "--bag", "nosuch.mcap"], ["nosuch.mcap", "not found"]),
    (["demo", "--rate", "0"], ["--rate"]),
], ids=["missing-bag", "zero-rate"])
def test_demo_refuses_bad_arguments_before_starting(tmp_path, argv, words):
    result = run_cli(*argv, "-o", tmp_path / "m.json", cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    (line,) = result.stderr.splitlines()
    assert line.startswith(ERROR_PREFIX)
    for word in words:
        assert word in line
    assert not (tmp_path / "m.json").exists()


def test_the_docs_state_the_critical_mode_share_that_sweep_computes(model_path, capsys):
    out = run_json(capsys, "sweep", model_path, "--theta", "45", "--speeds", "15:16:1",
                   "--modes", "v1,w2")
    share = out["critical_mode"]["out_of_plane_share"]
    page = (REPO_ROOT / "doc" / "validation.md").read_text(encoding="utf-8")
    assert f"{round(100 * share)} % out-of-plane" in page
    assert f"{round(100 * (1 - share))} % out-of-plane" not in page


# ---------------------------------------------------------------------------
# The whole wind rose: the symmetry group on the shipped seed set


@pytest.mark.parametrize("theta", ["225", "315", "-45", "135"])
def test_margin_at_the_images_of_45_degrees_has_the_v_cr_of_45(seed_only_path, model_path,
                                                              capsys, theta):
    """theta -> 180 - theta, theta + 180, -theta leave the linear problem unchanged, so the
    calibrated data (beta >= 0) assess the whole circle: the design onset reappears at each
    image, with the calibrated coefficients alone and with the shipped sets (at 16 m/s,
    inside the calibrated set's Reynolds range)."""
    for path, name in ((seed_only_path, "paper_calibrated"), (model_path, "seed_2c_calibrated")):
        at_45 = run_json(capsys, "margin", path, "--theta", "45", "--speed", "16")
        image = run_json(capsys, "margin", path, f"--theta={theta}", "--speed", "16")
        assert image["assessed"] is True
        assert image["coefficient_set"] == at_45["coefficient_set"] == name
        assert image["V_cr"] == pytest.approx(at_45["V_cr"], rel=1e-9)
        assert image["V_cr"] == pytest.approx(15.7, abs=1e-3)
        assert abs(image["beta_deg"]) == pytest.approx(30.0, abs=1e-9)


def test_margin_json_reports_reynolds_and_windows(model_path, capsys):
    out = run_json(capsys, "margin", model_path, "--theta", "0", "--speed", "20")
    assert out["coefficient_set"] == "smooth_cylinder"
    assert out["reynolds"] == pytest.approx(20 * 1.6 * 0.16 / 1.5e-5, rel=1e-12)
    (window,) = out["unstable_windows"]  # the drag-crisis window of the smooth cylinder
    assert window[0] == pytest.approx(out["V_cr"], rel=1e-12)
    assert window[0] < window[1] < 40.0


def test_aero_compare_shows_the_reynolds_term_opening_the_smooth_cylinder_window(capsys):
    status = cli.main(["aero-compare", str(SEED_CABLE), "--thetas", "0,45", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert status == 0 and out["coefficient_sets"] == ["seed_2c_calibrated",
                                                       "smooth_cylinder"]
    normal, design = out["rows"]
    assert normal["sets"]["seed_2c_calibrated"] is None  # beta 0: outside the calibration
    smooth = normal["sets"]["smooth_cylinder"]
    assert smooth["V_cr_without_re"] == "inf"  # no drag crisis term: no onset at all
    assert isinstance(smooth["V_cr"], float) and smooth["delta_re"] == "-inf"
    seed = design["sets"]["seed_2c_calibrated"]
    assert seed["V_cr"] == pytest.approx(15.7, abs=1e-3)
    assert seed["delta_re"] == 0.0  # no Reynolds axis: the term does not exist


def test_precompute_with_two_aero_sets_uses_them_in_the_order_given(tmp_path, capsys):
    """--aero twice replaces the cable file's list: here the generic set first, so it
    decides every direction and the calibrated set behind it none."""
    out = tmp_path / "two.model.json"
    smooth = REPO_ROOT / "config" / "aero" / "smooth_cylinder.yaml"
    summary = run_json(capsys, "precompute", SEED_CABLE, "--aero", smooth, "--aero", SEED_AERO,
                       "-o", out)
    table = summary["direction_table"]
    assert table["assessed_fraction"] == 1.0
    assert table["set_fractions"] == {"smooth_cylinder": 1.0, "seed_2c_calibrated": 0.0}
    assert [s.name for s in model_file.load_model(out).aero_sets] == [
        "smooth_cylinder", "seed_2c_calibrated"]
    margin = run_json(capsys, "margin", out, "--theta", "45", "--speed", "10")
    assert margin["coefficient_set"] == "smooth_cylinder"
    assert margin["V_cr"] == pytest.approx(20.41, abs=0.005)  # doc/validation.md's generic column
    # The same set twice is a mistake: one line, status 2.
    status = cli.main(["precompute", str(SEED_CABLE), "--aero", str(SEED_AERO), "--aero",
                       str(SEED_AERO), "-o", str(tmp_path / "same.model.json")])
    assert status == 2
    assert "two coefficient sets of the same name" in capsys.readouterr().err


@pytest.mark.parametrize("speed", [0.0, 0.3, 0.7, 500.0, 700.0])
def test_a_speed_above_the_reynolds_range_of_the_deciding_set_is_not_assessed(
        model_path, capsys, speed):
    """At theta 0 (beta 0) the smooth cylinder decides; its data hold for Re_N 1e4 to
    1e7, i.e. reference speeds of about 0.59 to 586 m/s on the paper's stay; below, a calm,
    it holds its coefficients (assessed, ``calm``); above, the wind is not assessed."""
    model = model_file.load_model(model_path)
    smooth = next(s for s in model.aero_sets if s.name == "smooth_cylinder")
    out = run_json(capsys, "margin", model_path, "--theta", "0", "--speed", speed)
    reynolds = speed * model.speed_factor * model.diameter / smooth.viscosity(
        model.kinematic_viscosity)
    assert out["reynolds"] == pytest.approx(reynolds, rel=1e-12)
    assert out["reynolds_basis"] == "normal"  # beta 0: the normal and total flow agree
    low, high = smooth.valid_reynolds
    assert out["reynolds_range"] == [low, high]
    assert out["assessed"] is (reynolds <= high)
    assert out["calm"] is (reynolds < low)
    if reynolds <= high:
        assert out["coefficient_set"] == "smooth_cylinder" and out["margin"] is not None
        # What the monitor says of a steady wind (it refuses speeds above speed_limit).
        assert out["level"] == (None if speed > 100.0 else "OK")
    else:
        assert out["margin"] is None and out["V_cr"] is None
        assert "outside the Reynolds-number range" in out["reason"]
        assert "smooth_cylinder" in out["reason"]
        assert out["level"] is None  # the monitor refuses speeds above speed_limit


def _table_rows(text: str, after: str) -> list[list[str]]:
    """Body rows of the first markdown table following ``after`` in ``text``; the
    typographic minus read as '-'."""
    lines = text[text.index(after):].splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("|---"))
    rows = []
    for line in lines[start + 1:]:
        if not line.startswith("|"):
            break
        rows.append([cell.strip().replace("\u2212", "-") for cell in line.strip("|").split("|")])
    return rows


def test_the_docs_reynolds_comparison_table_is_what_aero_compare_prints(capsys):
    """The ΔV_cr table of doc/validation.md (calibrated vs generic set, with and without
    the Reynolds term) is recomputed by the command it quotes."""
    readme = (REPO_ROOT / "doc" / "validation.md").read_text(encoding="utf-8")
    quoted = re.search(r"^cable-gallop aero-compare\s+config/cables/seed_2c\.yaml\s+"
                       r"--thetas ([0-9.,]+)$", readme, flags=re.M)
    assert quoted, "doc/validation.md no longer quotes the aero-compare command"
    assert cli.main(["aero-compare", str(SEED_CABLE), "--thetas", quoted.group(1)]) == 0
    printed = _table_rows(capsys.readouterr().out, "| theta_r")
    assert len(printed) == len(quoted.group(1).split(",")) >= 5
    assert _table_rows(readme, quoted.group(0)) == printed
