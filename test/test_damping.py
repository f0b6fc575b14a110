"""Damping demand and viscous dampers, each checked against an independent method.

- The demand (a root in the structural damping ratio on sampled speeds) is put back into
  the linear model and the model's own onset search finds V_cr = V_design; 1 % less
  damping gives an onset below V_design.
- The exact damped modes (Chebyshev collocation with the damper's kink) against the exact
  transcendental equation of a taut string with a viscous damper, and against Krenk's
  universal curve (peak 0.5 at kappa = 1) and its sag factor for a shallow cable.
- Bad input: one error line, exit 2.
"""

from __future__ import annotations

import cmath
import json
import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar

from cable_gallop_ros import cli
from cable_gallop_ros.config import cable_from_mapping
from cable_gallop_ros.damping_demand import (
    damping_reserve,
    demand_at,
    demand_for_model,
    demand_rose,
)
from cable_gallop_ros.errors import InputError
from cable_gallop_ros.mechanics.catenary import CableProperties, solve_static
from cable_gallop_ros.mechanics.damper import (
    Damper,
    _scaled,
    anchorage_factor,
    continuum_eigenvalues,
    damped_family,
    damped_modes,
    equivalent_model,
    irvine_parameter,
    irvine_symmetric_frequency,
    modal_damping_ratios,
    sag_factor,
    with_modal_damping,
)
from cable_gallop_ros.mechanics.directions import stability_problem_at
from cable_gallop_ros.mechanics.modes import solve_modes
from cable_gallop_ros.precompute import config_from_model, galerkin_for, solve_cable
from cable_gallop_ros.yaml_fields import ConfigError

SEED_CABLE = Path(__file__).resolve().parents[1] / "config" / "cables" / "seed_2c.yaml"

# ---------------------------------------------------------------------------
# Damping demand


def onset_windows(model, ratios: dict[str, float], theta: float, top: float):
    """Unstable windows [m/s] of ``model`` at ``theta`` [rad] with structural damping
    ``ratios``, from the stability module's exact onset search up to ``top`` [m/s]."""
    galerkin = with_modal_damping(model.galerkin, ratios)
    problem = stability_problem_at(galerkin, model.aero_sets, model.inclination,
                                   model.speed_factor, theta, diameter=model.diameter,
                                   kinematic_viscosity=model.kinematic_viscosity)
    search = problem.find_onsets(top)
    return list(search.windows) if search else []


@pytest.mark.parametrize("theta_deg, design_speed", [(43.3, 15.0), (45.0, 20.0)])
def test_demand_puts_the_onset_at_the_design_speed(seed_model, theta_deg, design_speed):
    """Where the growth rate rises with speed (the calibrated set at the design
    direction and at the least-V_cr direction), the demand makes V_cr = V_design."""
    theta = math.radians(theta_deg)
    demand = demand_for_model(seed_model, theta, design_speed)
    assert demand.assessed and demand.governing_speed == pytest.approx(design_speed)
    assert all(0.0 < z < 0.05 for z in demand.required.values())
    windows = onset_windows(seed_model, demand.required, theta, 3.0 * design_speed)
    assert windows[0][0] == pytest.approx(design_speed, rel=2e-4)
    assert windows[0][0] >= design_speed * (1.0 - 1e-9)
    less = {label: 0.99 * z for label, z in demand.required.items()}
    assert onset_windows(seed_model, less, theta, 3.0 * design_speed)[0][0] < design_speed


def test_demand_closes_a_window_below_the_design_speed(seed_model):
    """Near theta_r = 0 the smooth cylinder's drag crisis makes the growth rate peak
    below 20 m/s: the demand is set there (governing speed below V_design); with it no
    window opens below V_design, with 1 % less a closed window opens around that speed."""
    theta = math.radians(0.07)
    demand = demand_for_model(seed_model, theta, 20.0)
    assert demand.governing_speed < 19.9
    assert [w for w in onset_windows(seed_model, demand.required, theta, 20.0)
            if w[0] < 20.0] == []
    less = {label: 0.99 * z for label, z in demand.required.items()}
    (low, high), = onset_windows(seed_model, less, theta, 20.0)
    assert low < demand.governing_speed < high < 20.0


def test_no_demand_where_stable_without_damping(seed_model):
    """theta_r = 20 deg has its onset above 15 m/s with no structural damping at all."""
    demand = demand_for_model(seed_model, math.radians(20.0), 15.0)
    assert demand.assessed and set(demand.required.values()) == {0.0}
    assert math.isnan(demand.governing_speed) and demand.coefficient_set == ""
    assert onset_windows(seed_model, demand.required, math.radians(20.0), 15.0) == []


def test_demand_rose_worst_direction(seed_model):
    """The worst direction carries the largest demand of every direction computed, and
    the envelope is the largest per mode."""
    rose = demand_rose(seed_model, 15.0, step_deg=10.0)
    largest = [d.largest for d in rose.directions if d.assessed]
    assert rose.worst.largest >= max(largest) * (1.0 - 1e-12)
    envelope = rose.envelope()
    for label in seed_model.galerkin.labels:
        assert envelope[label] == max(d.required[label] for d in rose.directions
                                      if d.assessed)


@pytest.mark.parametrize("speed", [-1.0, 0.0, math.nan, math.inf])
def test_demand_rejects_a_bad_design_speed(seed_model, speed):
    with pytest.raises(InputError, match="design speed must be a positive number"):
        demand_at(seed_model.galerkin, seed_model.aero_sets, seed_model.inclination,
                  seed_model.speed_factor, 0.5, speed)


@pytest.mark.parametrize("value", ["-3", "nan", "inf"])
def test_cli_rejects_a_bad_design_speed(model_path, value, capsys):
    assert cli.main(["damping-demand", str(model_path), f"--design-speed={value}",
                     "--json"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("cable-gallop: error: --design-speed")


def test_cli_json(loaded_model, model_path, capsys):
    """The command's JSON (in its own process): the worst direction's demand is the
    largest of by_direction; the guide's Scruton number from its formula."""
    result = subprocess.run([sys.executable, "-m", "cable_gallop_ros.cli", "damping-demand",
                             str(model_path), "--design-speed", "15", "--step", "10",
                             "--guide-constant", "40", "--json"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert out["design_speed"] == 15.0
    worst = max(out["required_damping_ratio"].values())
    assert all(max(d["required_damping_ratio"].values(), default=0.0) <= worst * (1 + 1e-9)
               for d in out["by_direction"])
    # Sc = (U / (c f D))^2 of the lowest mode, U = k_v V_design
    omega0 = config_from_model(loaded_model).cable.reference_frequency
    f1 = float(loaded_model.galerkin.frequencies.min()) * omega0 / (2 * math.pi)
    assert out["guide_criterion"]["scruton_number_required"] == pytest.approx(
        (1.6 * 15.0 / (40.0 * f1 * 0.16)) ** 2, rel=1e-9)


# ---------------------------------------------------------------------------
# The damper: exact damped modes


def horizontal_cable(extra_length: float) -> CableProperties:
    """A 100 m horizontal cable (uniform tension) 100 m + ``extra_length`` long."""
    return CableProperties(chord_length=100.0, chord_inclination=0.0,
                           cable_length=100.0 + extra_length, mass_per_length=60.8,
                           diameter=0.16, elastic_modulus=2.1e11)


@pytest.fixture(scope="module")
def taut():
    """A horizontal cable pulled taut (Irvine's lambda^2 about 0.008)."""
    static = solve_static(horizontal_cable(1e-4))
    assert irvine_parameter(static) < 0.01
    return static


def string_eigenvalue(n: int, position: float, coefficient: float, tension: float) -> complex:
    """The n-th eigenvalue of a taut string of unit length, unit mass and tension
    ``tension`` with a dashpot ``coefficient`` at ``position`` (all nondimensional), from
    the exact frequency equation sin k = -i (c / sqrt(T)) sin(k a) sin(k (1 - a)),
    lambda = i k sqrt(T) (Newton, continued in c from the undamped root n pi)."""
    k = complex(n * math.pi)
    a = position
    for c in np.linspace(0.0, coefficient, 41)[1:]:
        r = -1j * c / math.sqrt(tension)
        for _ in range(60):
            f = cmath.sin(k) - r * cmath.sin(k * a) * cmath.sin(k * (1 - a))
            df = cmath.cos(k) - r * (a * cmath.cos(k * a) * cmath.sin(k * (1 - a))
                                     + (1 - a) * cmath.sin(k * a) * cmath.cos(k * (1 - a)))
            step = f / df
            k -= step
            if abs(step) < 1e-14 * abs(k):
                break
    return 1j * k * math.sqrt(tension)


def damper_for(static, family: str, number: int, fraction: float, eta: float,
               omega: float) -> Damper:
    """The damper at x_d = fraction * l with parameter eta = c omega x_d / T(x_d)."""
    position = fraction * static.cable.cable_length
    tension = float(static.tension(np.array([position]))[0])
    return Damper(position, eta * tension / (omega * position), 0.0,
                  "in" if family == "v" else "out")


@pytest.mark.parametrize("number", [1, 2, 3])
def test_damped_string_against_the_exact_frequency_equation(taut, number):
    tau = float(taut.nondimensional_tension(0.5))
    omega = number * math.pi * math.sqrt(tau) * taut.cable.reference_frequency
    for fraction, eta in ((0.01, 0.3), (0.02, 1.0), (0.05, 3.0)):
        damper = damper_for(taut, "w", number, fraction, eta, omega)
        solved = damped_family(taut, "w", (damper,), number)
        exact = string_eigenvalue(number, fraction, _scaled(damper, taut).c, tau)
        assert abs(solved.eigenvalues[number - 1] - exact) < 1e-5 * abs(exact)


@pytest.mark.parametrize("number", [1, 2, 3])
def test_universal_curve_peak(taut, number):
    """Peak zeta_n / (x_d/L) within 2 % of 0.5, at kappa within 2 % of 1 (x_d = 1 % L)."""
    tau = float(taut.nondimensional_tension(0.5))
    omega = number * math.pi * math.sqrt(tau) * taut.cable.reference_frequency

    def ratio(log_eta: float) -> float:
        damper = damper_for(taut, "w", number, 0.01, math.exp(log_eta), omega)
        return damped_family(taut, "w", (damper,), number).damping_ratios[number - 1] / 0.01

    best = minimize_scalar(lambda x: -ratio(x), bounds=(-1.0, 1.0), method="bounded",
                           options={"xatol": 1e-3})
    assert -best.fun == pytest.approx(0.5, rel=0.02)
    assert math.exp(best.x) == pytest.approx(1.0, rel=0.02)


@pytest.mark.parametrize("lambda_squared", [0.5, 5.0, 15.0])
def test_sag_factor_of_the_first_symmetric_mode(lambda_squared):
    """A shallow horizontal cable below the crossover (lambda^2 < 4 pi^2): the model's v1
    is Irvine's symmetric mode, and its damping by a damper at 1 % of the span follows
    R eta / (1 + eta^2) with the sag factor R (within 5 %; the error grows towards the
    crossover, where R -> 0)."""
    extra = math.exp(brentq(lambda x: math.log(irvine_parameter(solve_static(
        horizontal_cable(math.exp(x)))) / lambda_squared), math.log(1e-6), math.log(1.0)))
    static = solve_static(horizontal_cable(extra))
    in_plane, _ = solve_modes(static, 1, 1, 64)
    omega = float(in_plane.frequencies[0]) * static.cable.reference_frequency
    bar = omega * static.cable.chord_length / math.sqrt(static.horizontal_tension / 60.8)
    assert bar == pytest.approx(irvine_symmetric_frequency(lambda_squared), rel=1e-3)
    factor = sag_factor(lambda_squared)
    assert factor < 1.0
    for eta in (0.5, 1.0, 2.0):
        damper = damper_for(static, "v", 1, 0.01, eta, omega)
        zeta = damped_family(static, "v", (damper,), 1).damping_ratios[0]
        assert zeta / 0.01 == pytest.approx(factor * eta / (1 + eta**2), rel=0.05)


def test_installed_damper_in_the_cable_file(seed_config):
    """A `dampers:` entry of a cable file: each mode of the plane it acts in gains the
    exact damped mode's damping ratio; the other plane keeps the material's."""
    source = dict(seed_config.source)
    source["dampers"] = [{"position": 14.0, "coefficient": 1.0e5, "plane": "out"}]
    config = cable_from_mapping(source, SEED_CABLE)
    labels = list(config.settings.modes)
    static, in_plane, out_of_plane = solve_cable(config, labels)
    ratios = modal_damping_ratios(galerkin_for(config, in_plane, out_of_plane, labels))
    exact = damped_family(static, "w", config.dampers, 2)
    for label in ("v1", "v2"):
        assert ratios[label] == pytest.approx(seed_config.damping_ratio, rel=1e-9)
    for n in (1, 2):
        assert ratios[f"w{n}"] == pytest.approx(seed_config.damping_ratio
                                                + exact.damping_ratios[n - 1], rel=1e-9)
        assert exact.damping_ratios[n - 1] > 0.002


@pytest.mark.parametrize("family, number", [("w", 1), ("w", 2), ("v", 1)])
def test_anchorage_factor_of_the_inclined_stay(seed_static, seed_modes, family, number):
    """On the paper's stay the tension grows along the span, so a damper near the lower
    anchorage does more than on a taut string (R about 1.08-1.11): the factor from the
    mode's end slope and modal mass against the exact damped mode at small eta."""
    modes = seed_modes[0] if family == "v" else seed_modes[1]
    factor = anchorage_factor(seed_static, modes, number)
    assert 1.05 < factor < 1.15
    omega = float(modes.frequencies[number - 1]) * seed_static.cable.reference_frequency
    damper = damper_for(seed_static, family, number, 0.005, 0.05, omega)
    zeta = damped_family(seed_static, family, (damper,), number).damping_ratios[number - 1]
    assert zeta / 0.005 == pytest.approx(factor * 0.05 / (1 + 0.05**2), rel=0.01)


def test_in_plane_damper_lowers_the_onset_confirmed_by_the_continuum(seed_config,
                                                                        seed_static,
                                                                        galerkin):
    """At theta = 45 deg an in-plane damper of 5.33e4 N s/m at 14 m moves v1's frequency
    onto w2's and the coupled mode gallops below the bare stay's V_cr (15.7 m/s): the
    reduced model (each mode with its exact damped eigenvalue) and the continuum with the
    damper and the distributed aerodynamic damping (`continuum_eigenvalues`, no modal
    truncation) agree: stable at 14.9 m/s, unstable at 15.5 m/s; the bare stay is stable
    at 15.5 m/s in both. (Material damping mass-proportional in both, a = 2 xi omega_v1.)"""
    c = seed_config
    a = 2.0 * c.damping_ratio * float(galerkin.frequencies[0])
    base = replace(galerkin, structural_damping=np.diag(np.full(galerkin.size, a)))
    zero = replace(galerkin, structural_damping=np.zeros_like(galerkin.structural_damping))

    def problem(model):
        return stability_problem_at(model, c.aero_sets, c.cable.chord_inclination,
                                    c.speed_factor, math.radians(45.0),
                                    diameter=c.cable.diameter,
                                    kinematic_viscosity=c.kinematic_viscosity)

    aero = problem(zero)

    def distributed(speed: float) -> np.ndarray:
        """The 2 x 2 aerodynamic damping per unit length G (v, w) behind the Galerkin
        C_a = G[f_i, f_j] P_ij (P the modes' projection), read back from the model."""
        n = galerkin.size
        state = aero.segment_at(speed).problem.state_matrices(np.array([speed]))[0]
        c_a = -galerkin.mass @ state[n:, n:]
        out = np.zeros((2, 2))
        for f in range(2):
            for g in range(2):
                pairs = [(i, j) for i in range(n) for j in range(n)
                         if galerkin.families[i] == f and galerkin.families[j] == g]
                i, j = max(pairs, key=lambda p: abs(galerkin.projection[p]))
                out[f, g] = c_a[i, j] / galerkin.projection[i, j]
        assert np.allclose(out[galerkin.families[:, None], galerkin.families[None, :]]
                           * galerkin.projection, c_a, atol=1e-12 * abs(c_a).max())
        return out

    def growth(dampers, speed: float) -> tuple[float, float]:
        """(continuum, reduced) largest real part of the modes near v1 and w2."""
        lam = continuum_eigenvalues(seed_static, dampers, distributed(speed), a)
        near = lam[(lam.imag > 0.085) & (lam.imag < 0.095)]
        model = equivalent_model(base, damped_modes(seed_static, dampers, list(galerkin.labels)))
        values = np.linalg.eigvals(problem(model).segment_at(speed).problem.state_matrices(
            np.array([speed]))[0])
        values = values[(values.imag > 0.085) & (values.imag < 0.095)]
        return float(near.real.max()), float(values.real.max())

    damper = (Damper(14.0, 5.33e4, 0.0, "in"),)
    assert all(g < 0 for g in growth((), 15.5))
    assert all(g < 0 for g in growth(damper, 14.9))
    assert all(g > 0 for g in growth(damper, 15.5))


@pytest.mark.parametrize("entry, message", [
    ({"position": 14.0, "coefficient": -1.0, "plane": "both"}, "coefficient"),
    ({"position": 14.0, "coefficient": 1e5, "plane": "up"}, "plane"),
    ({"position": 900.0, "coefficient": 1e5, "plane": "in"}, "position"),
    ({"position": math.nan, "coefficient": 1e5, "plane": "in"}, "position"),
    ({"position": 14.0, "coefficient": 1e5, "plane": "in", "mass": 3.0}, "mass"),
])
def test_a_bad_damper_entry_is_refused(seed_config, entry, message):
    source = dict(seed_config.source)
    source["dampers"] = [entry]
    with pytest.raises(ConfigError, match=rf"field 'dampers\[0\]\.{message}'"):
        cable_from_mapping(source, SEED_CABLE)


def string_eigenvalue_with(n: int, position: float, impedance, tension: float) -> complex:
    """The n-th eigenvalue of the unit taut string with a point impedance Z(lambda) at
    ``position``: sin k = -(Z(lambda) / (T k)) sin(k a) sin(k (1 - a)), lambda = i k sqrt(T)
    (secant iteration, continued in the impedance's scale from the undamped root)."""
    a = position
    k = complex(n * math.pi)
    for scale in np.linspace(0.0, 1.0, 41)[1:]:
        def f(k: complex, scale=scale) -> complex:
            z = scale * impedance(1j * k * math.sqrt(tension))
            return cmath.sin(k) + z / (tension * k) * cmath.sin(k * a) * cmath.sin(k * (1 - a))
        k0, k1 = k, k * (1 + 1e-7) + 1e-9j
        for _ in range(60):
            f0, f1 = f(k0), f(k1)
            if f1 == f0:
                break
            k0, k1 = k1, k1 - f1 * (k1 - k0) / (f1 - f0)
            if abs(k1 - k0) < 1e-14 * abs(k1):
                break
        k = k1
    return 1j * k * math.sqrt(tension)


@pytest.mark.parametrize("number", [1, 2])
def test_spring_and_flexible_support_against_the_exact_string(taut, number):
    """A parallel spring k (Z = c lambda + k) and a support of stiffness k_s in series
    (Z = k_s (c lambda + k) / (k_s + k + c lambda)) against the exact frequency equation;
    a very stiff support gives the rigid result, a soft one less damping."""
    tau = float(taut.nondimensional_tension(0.5))
    omega = number * math.pi * math.sqrt(tau) * taut.cable.reference_frequency
    base = damper_for(taut, "w", number, 0.02, 1.0, omega)
    tension = float(taut.tension(np.array([base.position]))[0])
    spring = 0.5 * tension / base.position
    cases = [replace(base, stiffness=spring),
             replace(base, support_stiffness=2.0 * tension / base.position),
             replace(base, stiffness=spring, support_stiffness=2.0 * tension / base.position)]
    for damper in cases:
        s = _scaled(damper, taut)
        if math.isfinite(s.k_support):
            def impedance(lam, s=s):
                return s.k_support * (s.c * lam + s.k) / (s.k_support + s.k + s.c * lam)
        else:
            def impedance(lam, s=s):
                return s.c * lam + s.k
        exact = string_eigenvalue_with(number, s.s, impedance, tau)
        solved = damped_family(taut, "w", (damper,), number).eigenvalues[number - 1]
        assert abs(solved - exact) < 1e-5 * abs(exact), damper
    rigid = damped_family(taut, "w", (base,), number).damping_ratios[number - 1]
    stiff = damped_family(taut, "w", (replace(base, support_stiffness=1e6 * tension
                                              / base.position),), number)
    soft = damped_family(taut, "w", (replace(base, support_stiffness=tension
                                             / base.position),), number)
    assert stiff.damping_ratios[number - 1] == pytest.approx(rigid, rel=1e-4)
    assert soft.damping_ratios[number - 1] < 0.8 * rigid


# ---------------------------------------------------------------------------
# Measured damping against the demand


def test_damping_reserve_arithmetic():
    """structural = measured - (model total - model structural); WARN only when an
    upper bound (reserve + 1.96 sigma) is below zero; an unmeasured mode has no reserve."""
    out = damping_reserve({"v1": 0.006, "w1": 0.004, "w2": math.nan},
                          {"v1": 0.001, "w1": 0.001, "w2": 0.001},
                          {"v1": 0.005, "w1": 0.006, "w2": 0.003},
                          {"v1": 0.001, "w1": 0.001, "w2": 0.001},
                          {"v1": 0.001, "w1": 0.0005, "w2": 0.0})
    v1, w1 = out["by_mode"]["v1"], out["by_mode"]["w1"]
    assert v1["structural"] == pytest.approx(0.002) and v1["reserve"] == pytest.approx(0.001)
    assert w1["structural"] == pytest.approx(-0.001)
    assert w1["upper"] == pytest.approx(-0.0015 + 0.00196)  # above zero: not short
    assert out["by_mode"]["w2"]["reserve"] is None
    assert out["level"] == "OK" and out["message"] == ""
    short = damping_reserve({"v1": 0.006}, {"v1": 0.001}, {"v1": 0.005}, {"v1": 0.001},
                            {"v1": 0.005})
    assert short["level"] == "WARN" and "not enough" in short["message"]
    assert damping_reserve({"v1": math.nan}, {"v1": 0.001}, {"v1": 0.005}, {"v1": 0.001},
                           {"v1": 0.005})["level"] is None


def test_identify_against_the_demand(repo_root):
    """The calm bag (the paper's stay, 2 m/s from 47 deg): for V_design = 20 m/s the
    direction needs no damping and the stay is not flagged; for 30 m/s it needs 1.5-3 %
    per mode, far more than any identified, and it is."""
    from cable_gallop_ros.cli.vibration_commands import _against_demand
    from cable_gallop_ros.vibration_analysis import identify_bag

    result = identify_bag(repo_root / "bags" / "vibration_calm.mcap", None)
    enough = _against_demand(result, 20.0)
    assert set(enough["damping_demand"].values()) == {0.0}
    assert enough["damping_reserve"]["level"] == "OK"
    short = _against_demand(result, 30.0)
    assert min(short["damping_demand"].values()) > 0.01
    assert short["damping_reserve"]["level"] == "WARN"
    for label, mode in short["damping_reserve"]["by_mode"].items():
        assert mode["upper"] < 0.0
        assert mode["structural"] == pytest.approx(
            result.damping_ratio[label] - result.model_damping_ratio[label]
            + modal_damping_ratios(result.stay.galerkin)[label])


# ---------------------------------------------------------------------------
# A wind along the span: refused (the demand and the design use the uniform wind)

PROFILE_CABLE = "config/cables/seed_2c_profile.yaml"


def one_error_line(captured) -> str:
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


def test_damping_demand_refuses_a_model_along_the_span(loaded_model, tmp_path, capsys):
    """The seed model relabelled with the local inclination: refused in one line, by the
    command and by the library, writing no figure."""
    from cable_gallop_ros.mechanics.span_wind import WindModel
    from cable_gallop_ros.model_file import save_model

    along = replace(loaded_model, wind_model=WindModel(
        speed_factor=loaded_model.speed_factor, local_inclination=True))
    path = tmp_path / "along.json"
    save_model(along, path)
    with pytest.raises(InputError, match="not available for a wind along the span"):
        demand_rose(along, 20.0)
    figures = tmp_path / "figures"
    assert cli.main(["damping-demand", str(path), "--design-speed", "20",
                     "--figures", str(figures)]) == 2
    line = one_error_line(capsys.readouterr())
    assert line.startswith("cable-gallop: error: the damping demand is not available for "
                           "a wind along the span yet")
    assert line.endswith("precompute with --wind-model uniform")
    assert not figures.exists() or not any(figures.iterdir())


def test_damper_and_identify_refuse_a_cable_along_the_span(repo_root, capsys):
    cable = str(repo_root / PROFILE_CABLE)
    assert cli.main(["damper", cable, "--design-speed", "20"]) == 2
    assert "the damper design is not available for a wind along the span yet" in \
        one_error_line(capsys.readouterr())
    bag = str(repo_root / "bags" / "vibration_calm.mcap")
    assert cli.main(["identify", bag, "--cable", cable, "--design-speed", "20"]) == 2
    assert "not available for a wind along the span yet; precompute with --wind-model " \
        "uniform" in one_error_line(capsys.readouterr())
