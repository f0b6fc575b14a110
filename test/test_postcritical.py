"""Limit cycles after the onset: Hopf type, branch against the normal form, the command.

The long time integrations (the branch against solve_ivp at five or six speeds per case,
minutes each) are the `postcritical --check-speeds` commands of doc/postcritical.md, whose
table they write (not every run converges there, and the page says which);
test_time_integration_relaxes_toward_the_branch runs the same code path for 20 periods."""

import json
import math

import numpy as np
import pytest

from cable_gallop_ros.cli import main
from cable_gallop_ros.errors import InputError
from cable_gallop_ros.mechanics.harmonic_balance import BranchSettings
from cable_gallop_ros.mechanics.hopf import SUBCRITICAL, SUPERCRITICAL, hopf_point, hopf_points
from cable_gallop_ros.mechanics.postcritical import (
    build_amplitude_table,
    continue_branch,
    direction_branches,
)
from cable_gallop_ros.mechanics.time_checks import time_integration_checks
from cable_gallop_ros.model_file import load_model


def _onset(nonlinear, setup, low, high):
    v, onset, segment = next(p for p in hopf_points(setup, (low, high)) if p[1])
    return hopf_point(nonlinear, setup, v, onset, segment)


def _small_cycles(nonlinear, setup, hopf):
    settings = BranchSettings(max_points=8, max_step=0.05, initial_step=0.02)
    return continue_branch(nonlinear, setup, hopf, (hopf.speed - 2.0, hopf.speed + 2.0),
                           settings).points


def test_design_point_onset_is_supercritical_with_sqrt_growth(nonlinear_design):
    """At theta = 45 deg the coupled v1-w2 onset (15.70 m/s) is supercritical: l1 < 0 and
    the harmonic-balance branch (exact eq. 7) grows above V_cr as the normal form's
    k sqrt(V - V_cr)."""
    nonlinear, setup = nonlinear_design
    hopf = _onset(nonlinear, setup, 12.6, 21.0)
    assert hopf.speed == pytest.approx(15.70, abs=0.01)
    assert hopf.type == SUPERCRITICAL and hopf.lyapunov_coefficient < 0.0
    labels = nonlinear.galerkin.labels
    shares = np.abs(hopf.eigenvector) ** 2
    assert shares[labels.index("v1")] > 0.2 and shares[labels.index("w2")] > 0.4  # coupled
    points = _small_cycles(nonlinear, setup, hopf)
    small = [p for p in points if 0.05 < p.amplitude_ratio < 0.3]
    assert small
    for p in small:
        assert p.speed > hopf.speed and p.stable
        predicted = hopf.onset_amplitude_coefficient * math.sqrt(p.speed - hopf.speed)
        assert p.amplitude_ratio == pytest.approx(predicted, rel=0.05)
        assert p.mode_participation["v1"] > 0.2 and p.mode_participation["w2"] > 0.4


def test_drag_crisis_onset_is_subcritical_with_a_fold_below(nonlinear_crisis):
    """At theta_r = 0 the smooth cylinder's window opens at 17.58 m/s in w1: l1 > 0, and
    the branch's small cycles exist below V_cr and are unstable."""
    nonlinear, setup = nonlinear_crisis
    hopf = _onset(nonlinear, setup, 15.0, 27.0)
    assert hopf.speed == pytest.approx(17.58, abs=0.01)
    assert hopf.type == SUBCRITICAL and hopf.lyapunov_coefficient > 0.0
    points = _small_cycles(nonlinear, setup, hopf)
    small = [p for p in points if 0.05 < p.amplitude_ratio < 0.3]
    assert small
    for p in small:
        assert p.speed < hopf.speed and not p.stable
    # The onset sits on the smooth cylinder's table node Re = 3e5 (PCHIP: continuous
    # slope, jumping curvature), so the cubic normal form is one-sided there and the
    # amplitude does not follow its sqrt law (doc/postcritical.md); the side does.


def test_cubic_force_gives_the_same_small_cycles(nonlinear_design):
    """Near the Hopf point eq. 8 and eq. 7 agree (they share derivatives to third order)."""
    nonlinear, setup = nonlinear_design
    hopf = _onset(nonlinear, setup, 12.6, 21.0)
    settings = BranchSettings(max_points=5, max_step=0.05, initial_step=0.02, aero="cubic")
    cubic = continue_branch(nonlinear, setup, hopf, (12.6, 21.0), settings).points
    exact = _small_cycles(nonlinear, setup, hopf)
    for a, b in zip(cubic[:2], exact[:2]):
        assert a.speed - hopf.speed == pytest.approx(b.speed - hopf.speed, rel=0.01)


def test_amplitude_table_reads_the_branches(nonlinear_design, seed_model):
    nonlinear, setup = nonlinear_design
    speeds = np.array([15.0, 15.5, 16.0, 16.25])
    table = build_amplitude_table(nonlinear, [setup.problem], seed_model.inclination,
                                  seed_model.speed_factor, setup.air_density,
                                  setup.diameter, speeds, setup.kinematic_viscosity,
                                  BranchSettings(max_speed_step=0.25))
    result = direction_branches(nonlinear, setup, (15.0, 16.25),
                                BranchSettings(max_speed_step=0.25))
    assert table.hopf_type == (SUPERCRITICAL,)
    assert table.amplitude_ratio[0, 0] == 0.0  # stable at rest below V_cr
    for v in speeds:
        expected = result.predicted_amplitude(float(v))
        assert table.lookup(math.radians(45.0), float(v)) == pytest.approx(expected, nan_ok=True)
        assert table.lookup(math.radians(135.0), float(v)) == pytest.approx(expected, nan_ok=True)
    assert 0.5 < table.amplitude_ratio[0, 2] < 2.0  # about 0.8 b at 16 m/s


def test_postcritical_command_json(model_path, capsys):
    status = main(["postcritical", str(model_path), "--theta", "45", "--speeds",
                   "15:16.5:0.25", "--checks", "0", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert status == 0
    assert out["hopf"]["type"] == "supercritical"
    assert out["hopf"]["V"] == pytest.approx(15.70, abs=0.01)
    assert out["hopf"]["lowest_cycle_speed"] == pytest.approx(out["hopf"]["V"], abs=0.01)
    point = out["branches"][0]["points"][3]
    for key in ("speed", "amplitude_m", "amplitude_ratio", "frequency_hz", "stable",
                "floquet_max", "mode_participation"):
        assert key in point
    assert point["amplitude_m"] == pytest.approx(point["amplitude_ratio"] * 0.16)
    sensor = point["sensors"][0]
    assert sensor["position"] == 0.2 and sensor["acceleration_a3_m_s2"] > 0.0
    assert out["time_integration_checks"] == []


@pytest.mark.parametrize("argv, text", [
    (["--theta", "45", "--speeds", "16:15:0.5"], "--speeds"),
    (["--speeds", "15:16:0.5"], "--direction"),
    (["--theta", "45", "--speeds", "15:16:0.5", "--sensors", "1.5"], "--sensors"),
])
def test_postcritical_command_refuses_bad_input(model_path, capsys, argv, text):
    status = main(["postcritical", str(model_path), *argv, "--checks", "0"])
    err = capsys.readouterr().err
    assert status == 2 and err.startswith("cable-gallop: error:") and text in err


def test_time_integration_relaxes_toward_the_branch(nonlinear_design):
    """The checks' code path, short: at 16.25 m/s (design direction, a stable v1-w2
    cycle of about 1.09 b) 20 periods from 0.5 and 1.5 x the cycle's state move toward
    the branch's amplitude (near V_cr the cycle attracts over hours: not converged)."""
    nonlinear, setup = nonlinear_design
    result = direction_branches(nonlinear, setup, (15.0, 16.5),
                                BranchSettings(max_speed_step=0.25))
    small, large = time_integration_checks(nonlinear, result, [16.25], factors=(0.5, 1.5),
                                           max_periods=20)
    branch = result.predicted_amplitude(16.25)
    assert 0.9 < branch < 1.3
    for check in (small, large):
        assert check.branch_amplitude_ratio == pytest.approx(branch, rel=0.01)
        assert check.periods == pytest.approx(20.0) and not check.converged
        assert abs(check.amplitude_ratio - branch) < abs(check.initial_amplitude_ratio - branch)
        assert check.deviation == pytest.approx(
            (check.amplitude_ratio - check.branch_amplitude_ratio) / branch, rel=0.05)
    assert small.initial_amplitude_ratio < branch < large.initial_amplitude_ratio
    with pytest.raises(InputError, match="no stable cycle at 15.2 m/s"):
        time_integration_checks(nonlinear, result, [15.2], max_periods=20)


def test_precompute_postcritical_table_reaches_margin(repo_root, tmp_path, capsys):
    """precompute --postcritical stores the table (one direction here); margin --json
    reads predicted_amplitude_m from it: the branch's cycle at 16 m/s, null at rest."""
    path, cable = tmp_path / "seed.model.json", str(repo_root / "config/cables/seed_2c.yaml")
    assert main(["precompute", cable, "-o", str(path),
                 "--postcritical", "--postcritical-thetas", "45:45:1",
                 "--postcritical-speeds", "15:16.5:0.5"]) == 0
    assert "amplitude table: 1 directions x 4 speeds" in capsys.readouterr().out
    model = load_model(path)
    assert model.amplitude_table.hopf_type == (SUPERCRITICAL,)
    amplitudes = {}
    for speed in ("15", "16"):
        assert main(["margin", str(path), "--speed", speed, "--theta", "45", "--json"]) == 0
        amplitudes[speed] = json.loads(capsys.readouterr().out)["predicted_amplitude_m"]
    assert amplitudes["15"] is None
    ratio = model.amplitude_table.amplitude_ratio[0, 2]
    assert 0.5 < ratio < 1.0 and amplitudes["16"] == pytest.approx(ratio * model.diameter)
    assert main(["precompute", cable, "-o", str(path), "--postcritical",
                 "--postcritical-thetas", "0:120:10"]) == 2
    assert "--postcritical-thetas" in capsys.readouterr().err


@pytest.mark.parametrize("argv, text", [
    (["--speeds", "15:16:0.5"], "--thetas"),
    (["--thetas", "45,x", "--speeds", "15:16:0.5"], "--thetas"),
    (["--thetas", "45,400", "--speeds", "15:16:0.5"], "--thetas"),
    (["--thetas", "45"], "--speeds"),
])
def test_plot_postcritical_refuses_bad_input(model_path, tmp_path, capsys, argv, text):
    status = main(["plot", "postcritical", str(model_path), "-o", str(tmp_path), *argv])
    err = capsys.readouterr().err
    assert status == 2 and err.startswith("cable-gallop: error:") and text in err, err
    assert not list(tmp_path.iterdir())  # nothing written


# ---------------------------------------------------------------------------
# A wind along the span: refused (the branches use the uniform wind k_v V)

ALONG_SPAN = "not available for a wind along the span yet; precompute with --wind-model uniform"


def _one_error_line(capsys) -> str:
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert captured.out == "" and len(lines) == 1, captured
    assert lines[0].startswith("cable-gallop: error: ")
    return lines[0]


def test_precompute_postcritical_refuses_a_cable_along_the_span(repo_root, tmp_path,
                                                                capsys):
    """Refused before the build: nothing written."""
    path = tmp_path / "profile.model.json"
    assert main(["precompute", str(repo_root / "config/cables/seed_2c_profile.yaml"), "-o",
                 str(path), "--postcritical"]) == 2
    assert _one_error_line(capsys).endswith(
        "the postcritical amplitude table is " + ALONG_SPAN)
    assert not path.exists()


def test_postcritical_refuses_a_model_along_the_span(loaded_model, tmp_path, capsys):
    """The seed model relabelled with the local inclination: the command, the figure and
    the amplitude table refuse it."""
    from dataclasses import replace

    from cable_gallop_ros.mechanics.span_wind import WindModel
    from cable_gallop_ros.model_file import save_model
    from cable_gallop_ros.precompute import with_amplitude_table

    along = replace(loaded_model, wind_model=WindModel(
        speed_factor=loaded_model.speed_factor, local_inclination=True))
    path = tmp_path / "along.model.json"
    save_model(along, path)
    assert main(["postcritical", str(path), "--theta", "45", "--speeds", "15:16:0.5",
                 "--checks", "0", "--json"]) == 2
    assert ALONG_SPAN in _one_error_line(capsys)
    figures = tmp_path / "figures"
    assert main(["plot", "postcritical", str(path), "-o", str(figures), "--thetas", "45",
                 "--speeds", "15:16:0.5"]) == 2
    assert ALONG_SPAN in _one_error_line(capsys)
    assert not figures.exists() or not any(figures.iterdir())
    with pytest.raises(InputError, match="amplitude table is not available for a wind"):
        with_amplitude_table(along, np.array([45.0]), np.array([15.0, 16.0]))


def test_a_window_above_the_onset_still_finds_its_branch(nonlinear_design):
    """Speeds that start above V_cr (15.70 m/s at 45 deg): the Hopf point below the window
    is still found and its branch continued into the window, so the window's cycles are
    those of the wider range (before: no Hopf point, "not periodic" everywhere)."""
    nonlinear, setup = nonlinear_design
    settings = BranchSettings(max_speed_step=0.25)
    inside = direction_branches(nonlinear, setup, (16.0, 16.25), settings)
    wide = direction_branches(nonlinear, setup, (15.0, 16.25), settings)
    assert inside.onset is not None
    assert inside.onset.speed == pytest.approx(wide.onset.speed, abs=1e-6)
    for v in (16.0, 16.25):
        assert inside.predicted_amplitude(v) > 0.5
        assert inside.predicted_amplitude(v) == pytest.approx(wide.predicted_amplitude(v),
                                                              rel=0.02)


def test_modal_amplitudes_are_the_first_harmonics_at_the_antinode(nonlinear_design):
    """modal_amplitude_ratio: the first harmonic of each q_i times max |psi_i|, over b,
    read from a time series of the cycle (FFT of 64 samples of one period); the
    predicted modal amplitudes are the largest stable cycle's."""
    from cable_gallop_ros.mechanics.harmonic_balance import HarmonicBalance

    nonlinear, setup = nonlinear_design
    result = direction_branches(nonlinear, setup, (15.0, 16.25),
                                BranchSettings(max_speed_step=0.25))
    branch = result.branches[0]
    point = min((p for p in branch.points if p.stable), key=lambda p: abs(p.speed - 16.0))
    hb = HarmonicBalance(nonlinear, setup, branch.hopf.segment, BranchSettings())
    q = hb.state_at(point.state, 2.0 * np.pi * np.arange(64) / 64)[:, :nonlinear.size]
    first = 2.0 * np.abs(np.fft.rfft(q, axis=0)[1]) / 64  # m
    peak = np.abs(nonlinear.span_shapes).max(axis=1)
    for k, label in enumerate(nonlinear.galerkin.labels):
        expected = first[k] * peak[k] / 0.16
        assert point.modal_amplitude_ratio[label] == pytest.approx(expected, rel=1e-9,
                                                                   abs=1e-12)
    assert point.modal_amplitude_ratio["w2"] > point.modal_amplitude_ratio["v1"] > 0.1
    modal = result.predicted_modal_amplitudes(point.speed)
    assert modal["w2"] == pytest.approx(point.modal_amplitude_ratio["w2"], rel=1e-6)
    assert result.predicted_modal_amplitudes(15.0) == dict.fromkeys(modal, 0.0)


def test_without_elastic_terms_the_coupled_cycle_is_larger(nonlinear_design, seed_model):
    """Form "none" (a linear structure, synth-vibration's default): at 45 deg the dynamic
    tension is what keeps the v1-w2 cycle small near the onset."""
    from postcritical_support import nonlinear_setup

    none, setup = nonlinear_setup(seed_model, 45.0, form="none")
    assert not np.any(none.elastic.force(np.array([0.3, 0.1, 0.2, 0.4])))
    settings = BranchSettings(max_speed_step=0.25)
    linear = direction_branches(none, setup, (15.0, 16.25), settings)
    rederived = direction_branches(nonlinear_design[0], setup, (15.0, 16.25), settings)
    assert linear.predicted_amplitude(16.25) > 2.0 * rederived.predicted_amplitude(16.25)


def test_a_branch_passes_a_fold_just_below_the_window(nonlinear_crisis):
    """theta_r = 0, speeds 17.3-18 m/s: the w1 branch born at 17.58 m/s (subcritical)
    runs down to its fold at 17.15 m/s, below the window, and comes back as the stable
    cycle of about 59 b at 17.3 m/s (before: stopped at 17.3 m/s, read as rest)."""
    nonlinear, setup = nonlinear_crisis
    result = direction_branches(nonlinear, setup, (17.3, 18.0),
                                BranchSettings(max_speed_step=0.5))
    assert result.lowest_cycle_speed == pytest.approx(17.155, abs=0.01)
    assert result.predicted_amplitude(17.3) > 30.0
