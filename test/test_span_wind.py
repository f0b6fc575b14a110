"""Wind along the span (cable files' ``wind.profile`` and ``wind.local_inclination``).

The along-span damping (mechanics/span_wind.py: running integrals on a Chebyshev grid,
cut where the Reynolds number crosses a table break or a validity edge) is held against
a brute-force reading of the same physics: the exact nonlinear force of paper eq. 7 at
every point of a fine Gauss grid, its derivative in the cable velocity by central
differences, the deciding set chosen point by point, integrated piece by piece between
set changes located by bisection. And a flat profile at the chord's inclination must
give the paper's uniform model.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math

import numpy as np
import pytest

from cable_gallop_ros import aero_file, model_file, model_summary, precompute
from cable_gallop_ros import config as config_module
from cable_gallop_ros.mechanics import aero
from cable_gallop_ros.mechanics.directions import stability_problem_at
from cable_gallop_ros.mechanics.span_wind import SpanWind, WindModel
from cable_gallop_ros.mechanics.wind_profile import WindProfile
from cable_gallop_ros.yaml_fields import ConfigError

PROFILE_CABLE = "config/cables/seed_2c_profile.yaml"
EN1991_II = WindProfile(code="EN1991", lower_anchorage_height=50.0, terrain_category="II")


@pytest.fixture(scope="module")
def seed_span(seed_config, seed_static, seed_modes):
    """SpanWind(model) for the seed stay's static shape and 4 + 4 modes."""
    in_plane, out_of_plane = seed_modes
    shapes = {label: shape for family in (in_plane, out_of_plane)
              for label, shape in zip(family.labels(), family.shapes)}

    def make(model: WindModel) -> SpanWind:
        return SpanWind(seed_static, model, in_plane.grid, shapes)

    return make


def _onsets(galerkin, config, theta_deg, span):
    problem = stability_problem_at(
        galerkin, config.aero_sets, config.cable.chord_inclination, config.speed_factor,
        math.radians(theta_deg), diameter=config.cable.diameter,
        kinematic_viscosity=config.kinematic_viscosity, span=span)
    return problem.find_onsets(config.settings.max_speed)


@pytest.mark.parametrize("theta_deg", [10.0, 43.3, 45.0, 85.0])
def test_flat_wind_at_the_chord_reproduces_the_uniform_model(
        seed_config, galerkin, seed_span, theta_deg):
    """k_v constant and the chord's inclination, integrated along the span: the V_cr
    and windows of the paper's uniform model (both coefficient sets, Reynolds term)."""
    uniform = _onsets(galerkin, seed_config, theta_deg, None)
    flat = _onsets(galerkin, seed_config, theta_deg,
                   seed_span(WindModel(speed_factor=seed_config.speed_factor)))
    assert flat.critical_speed == pytest.approx(uniform.critical_speed, rel=0, abs=2e-9)
    assert len(flat.windows) == len(uniform.windows)
    for (a, b), (c, d) in zip(flat.windows, uniform.windows):
        assert a == pytest.approx(c, abs=2e-9)
        assert b == pytest.approx(d, abs=2e-9) if math.isfinite(d) else b == d


def _local_wind(theta: float, phi: np.ndarray) -> np.ndarray:
    """Unit horizontal wind at paper angle theta in the local basis of a cable element
    inclined phi (a1 along the tangent, a2 in plane, a3 out of plane)."""
    return np.stack([-math.sin(theta) * np.cos(phi), math.sin(theta) * np.sin(phi),
                     np.full(phi.shape, math.cos(theta))], axis=-1)


def _brute_force_jacobian(config, static, span, galerkin, theta, speed):
    """-dQ/dq_dot of the modal aerodynamic force Q_i = int_0^1 psi_i f_(family i) ds
    [N s/m^2 per unit modal velocity], by central differences of the nonlinear force,
    the deciding set chosen at every point by its local yaw and Reynolds number."""
    length = static.cable.cable_length
    sets = config.aero_sets
    nu = config.kinematic_viscosity
    b = config.cable.diameter

    def inclination(s):  # the tangent by differences of the shape: independent of span
        h = 1e-7
        x1, y1 = static.position(np.clip(s - h, 0, 1) * length)
        x2, y2 = static.position(np.clip(s + h, 0, 1) * length)
        return np.arctan2(y2 - y1, x2 - x1)

    def local(s):
        phi = inclination(s) if span.wind.local_inclination else np.full(
            s.shape, static.cable.chord_inclination)
        n = _local_wind(theta, phi)
        heights = span.wind.profile.lower_anchorage_height + static.position(s * length)[1]
        return n, span.wind.profile.factor(heights) * speed

    def owner(s):
        n, u = local(s)
        beta = np.arcsin(-n[..., 0])
        out = np.full(s.shape, -1)
        for k, c in enumerate(sets):
            ok = np.asarray(c.is_valid(beta), dtype=bool)
            if c.valid_reynolds is not None:
                re = u * b / c.viscosity(nu) * (np.cos(beta) if c.basis == "normal" else 1.0)
                lo, hi = c.valid_reynolds
                ok &= (re <= hi) & ((re >= lo) | c.hold_below_reynolds)
            out = np.where((out < 0) & ok, k, out)
        return out

    # set changes along the span: on a fine grid, then bisection
    grid = np.linspace(0.0, 1.0, 4001)
    who = owner(grid)
    assert np.all(who >= 0), "the brute force needs every point decided"
    edges = [0.0]
    for k in np.flatnonzero(who[1:] != who[:-1]):
        a, c = grid[k], grid[k + 1]
        for _ in range(60):
            m = 0.5 * (a + c)
            a, c = (m, c) if owner(np.array([m]))[0] == who[k] else (a, m)
        edges.append(0.5 * (a + c))
    edges.append(1.0)

    labels = list(galerkin.labels)
    points, weights = np.polynomial.legendre.leggauss(8)
    jac = np.zeros((len(labels), len(labels)))
    for low, high in zip(edges[:-1], edges[1:]):
        panels = np.linspace(low, high, 801)
        left, width = panels[:-1, None], np.diff(panels)[:, None]
        s = (left + 0.5 * width * (1.0 + points)).ravel()
        w = (0.5 * width * weights).ravel()
        n, u = local(s)
        k = owner(s)
        assert np.all(k == k[len(k) // 2]), "a piece between set changes has one set"
        psi = span.shape_values(labels, s)  # (n, p)
        for j, family in enumerate(galerkin.families):
            step = 1e-5
            forces = []
            for sign in (1.0, -1.0):
                velocity = np.zeros((len(s), 2))
                velocity[:, family] = sign * step * psi[j]
                forces.append(aero.nonlinear_force(
                    n, velocity, u, sets[k[0]], config.air_density, b, nu,
                    hold_at_limits=True))
            df = (forces[0] - forces[1]) / (2.0 * step)  # (p, 2)
            for i, row_family in enumerate(galerkin.families):
                jac[i, j] -= np.sum(w * psi[i] * df[:, row_family])
    return jac, len(edges) - 2


@pytest.mark.parametrize("theta_deg, speed, local_inclination", [
    (45.0, 19.7, True),    # the calibrated set on part of the span, smooth elsewhere
    (43.3, 13.0, False),   # the calibrated set's box edge crosses the span
    (10.0, 20.0, True),    # the smooth set alone, inside its drag crisis
])
def test_along_span_damping_matches_finite_differences_of_the_nonlinear_force(
        seed_config, seed_static, galerkin, seed_span, theta_deg, speed, local_inclination):
    span = seed_span(WindModel(profile=EN1991_II, local_inclination=local_inclination))
    theta = math.radians(theta_deg)
    damping = span.damping(galerkin, seed_config.aero_sets, theta,
                           diameter=seed_config.cable.diameter,
                           kinematic_viscosity=seed_config.kinematic_viscosity)
    per_speed = damping(np.array([speed]))[0]  # C_a / V, nondimensional
    # C_a = aero_scale U / cos beta A P and the force is -(rho b U / 2 cos beta) A: the
    # dimensional Jacobian is C_a V (rho b / 2) / aero_scale
    expected = per_speed * speed * 0.5 * seed_config.air_density * \
        seed_config.cable.diameter / galerkin.aero_scale
    brute, changes = _brute_force_jacobian(seed_config, seed_static, span, galerkin,
                                           theta, speed)
    scale = np.abs(brute).max()
    assert scale > 0.0
    # the brute force's own quadrature error is about 1e-8 of the largest entry
    np.testing.assert_allclose(expected, brute, rtol=0, atol=5e-8 * scale)
    if theta_deg != 10.0:
        assert changes >= 1, "the case meant to cross a set change along the span does"


def test_local_wind_formula_is_the_package_one():
    """The brute force's local wind (written out here) is the package's for one element."""
    for theta in (0.3, 1.1, 2.5):
        for phi in (0.6, 0.8, 0.95):
            np.testing.assert_allclose(_local_wind(theta, np.array(phi)),
                                       aero.horizontal_wind_local(theta, phi), atol=1e-15)


def test_profile_lowers_and_local_inclination_raises_the_design_speed(
        seed_config, galerkin, seed_span):
    """What the shipped stay shows at the paper's design point (theta = 45 deg): the
    profile alone (k_v 1.31-1.77, 1.64 at mid-span against 1.6) lowers V_cr a little, the
    local inclination (yaw 25-36 deg along the span) moves most of the span out of the
    calibrated set and V_cr rises by more than 3 m/s."""
    uniform = _onsets(galerkin, seed_config, 45.0, None).critical_speed
    profile = _onsets(galerkin, seed_config, 45.0,
                      seed_span(WindModel(profile=EN1991_II))).critical_speed
    both = _onsets(galerkin, seed_config, 45.0, seed_span(
        WindModel(profile=EN1991_II, local_inclination=True))).critical_speed
    assert uniform == pytest.approx(15.70, abs=0.005)
    assert uniform - 1.0 < profile < uniform
    assert both > uniform + 3.0


def test_mode_convergence_with_the_profile(seed_config, seed_static):
    """V_cr at the design point with 2+2, 4+4, 6+6 and 8+8 modes, profile and local
    inclination: the changes shrink and the last is below 1 %."""
    from cable_gallop_ros.mechanics.galerkin import build_galerkin
    from cable_gallop_ros.mechanics.modes import solve_modes

    c = seed_config
    in_plane, out_of_plane = solve_modes(seed_static, 8, 8, c.settings.collocation_order)
    shapes = {label: shape for family in (in_plane, out_of_plane)
              for label, shape in zip(family.labels(), family.shapes)}
    span = SpanWind(seed_static, WindModel(profile=EN1991_II, local_inclination=True),
                    in_plane.grid, shapes)
    speeds = []
    for count in (2, 4, 6, 8):
        labels = [f"v{k}" for k in range(1, count + 1)] + [f"w{k}" for k in range(1, count + 1)]
        model = build_galerkin(in_plane, out_of_plane, labels, c.damping_ratio,
                               c.air_density, c.cable.diameter, c.cable.mass_per_length,
                               c.cable.reference_frequency)
        speeds.append(_onsets(model, c, 45.0, span).critical_speed)
    changes = np.abs(np.diff(speeds))
    assert np.all(np.isfinite(speeds))
    assert changes[-1] <= changes[0] + 1e-9
    assert changes[-1] < 0.01 * speeds[-1]


# -- the cable file -------------------------------------------------------------------


def _cable_with_wind(tmp_path, repo_root, wind_yaml: str):
    text = (repo_root / "config" / "cables" / "seed_2c.yaml").read_text()
    start = text.index("wind:")
    end = text.index("aero:")
    text = text[:start] + wind_yaml + text[end:]
    text = text.replace("../aero/", str(repo_root / "config" / "aero") + "/")
    path = tmp_path / "cable.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("wind_yaml, message", [
    ("wind:\n  local_inclination: true\n", "speed_factor"),
    ("wind:\n  speed_factor: 1.6\n  profile: {code: power, exponent: 0.16, "
     "lower_anchorage_height: 50}\n", "not both"),
    ("wind:\n  profile: {code: EN1991, terrain_category: VII, lower_anchorage_height: 50}\n",
     "terrain_category"),
    ("wind:\n  profile: {code: EN1991, exponent: 0.2, terrain_category: II, "
     "lower_anchorage_height: 50}\n", "exponent"),
    ("wind:\n  profile: {code: power, lower_anchorage_height: 50}\n", "exponent"),
    ("wind:\n  profile: {code: ASCE7, terrain_category: II, lower_anchorage_height: 50}\n",
     "code"),
    ("wind:\n  profile: {code: EN1991, terrain_category: II, lower_anchorage_height: -5}\n",
     "lower_anchorage_height"),
    ("wind:\n  profile: {code: EN1991, terrain_category: II}\n", "lower_anchorage_height"),
    ("wind:\n  speed_factor: 1.6\n  local_inclination: yes please\n", "local_inclination"),
])
def test_bad_wind_sections_are_refused_with_the_key_named(tmp_path, repo_root, wind_yaml,
                                                          message):
    path = _cable_with_wind(tmp_path, repo_root, wind_yaml)
    with pytest.raises(ConfigError, match=message):
        config_module.load_cable(path)


def test_a_profile_section_gives_k_v_at_mid_span(tmp_path, repo_root):
    path = _cable_with_wind(tmp_path, repo_root, "wind:\n  profile: {code: power, "
                            "exponent: 0.16, lower_anchorage_height: 50}\n")
    loaded = config_module.load_cable(path)
    assert loaded.wind.kind == "profile" and not loaded.wind.local_inclination
    from cable_gallop_ros.mechanics.catenary import solve_static

    static = solve_static(loaded.cable)
    z_mid = 50.0 + static.position(np.array([0.5 * loaded.cable.cable_length]))[1][0]
    assert loaded.speed_factor == pytest.approx((z_mid / 10.0) ** 0.16, rel=1e-12)


# -- the model file -------------------------------------------------------------------


@pytest.fixture(scope="module")
def small_profile_model(repo_root):
    """The shipped profile stay on 2 + 2 modes with a coarse direction table (cheap)."""
    loaded = config_module.load_cable(repo_root / PROFILE_CABLE)
    settings = dataclasses.replace(loaded.settings, direction_max_step_deg=5.0,
                                   direction_tolerance=0.2, report_cases=())
    return precompute.build_model(dataclasses.replace(loaded, settings=settings))


def test_the_model_file_records_the_wind_model(small_profile_model, tmp_path):
    path = tmp_path / "profile.model.json"
    model_file.save_model(small_profile_model, path)
    loaded = model_file.load_model(path)
    assert loaded.wind_model == small_profile_model.wind_model
    assert loaded.wind_model.profile == EN1991_II
    payload = json.loads(path.read_text())["payload"]
    assert payload["wind_model"]["profile"]["code"] == "EN1991"
    # the loaded model answers as the built one (its span is rebuilt from the file)
    theta = math.radians(45.0)
    built = precompute.stability_at(small_profile_model, theta).find_onsets(150.0)
    again = precompute.stability_at(loaded, theta).find_onsets(150.0)
    assert again.critical_speed == pytest.approx(built.critical_speed, abs=1e-9)


def test_precompute_json_reports_the_wind_model(small_profile_model):
    summary = model_summary.wind_model_summary(small_profile_model)
    assert summary["kind"] == "profile" and summary["local_inclination"] is True
    assert 1.2 < summary["k_v_min"] < summary["k_v_mid"] < summary["k_v_max"] < 1.9
    low, high = summary["beta_range_deg"]
    assert 24.0 < low < 26.0 and 35.0 < high < 37.0  # the tangent turns 34-54 deg


def test_a_wrong_wind_model_in_a_model_file_is_refused(small_profile_model, tmp_path):
    path = tmp_path / "profile.model.json"
    model_file.save_model(small_profile_model, path)
    envelope = json.loads(path.read_text())
    for field, value in (("code", "EN1991; rm -rf /"), ("terrain_category", "IX"),
                         ("lower_anchorage_height", -3.0), ("height", 7.0)):
        damaged = json.loads(json.dumps(envelope))
        damaged["payload"]["wind_model"]["profile"][field] = value
        # a consistent digest: the reader's own checks must catch the content
        damaged["sha256"] = hashlib.sha256(
            model_file.canonical_json(damaged["payload"]).encode()).hexdigest()
        path.write_text(json.dumps(damaged))
        with pytest.raises(model_file.ModelFileError, match="wind_model"):
            model_file.load_model(path)


# -- the split of the coefficients into yaw and Reynolds-number parts ------------------


def _tensor_set():
    """A yaw x Re table with lift (total basis), held below its Reynolds range."""
    beta_deg = [20.0, 25.0, 30.0, 35.0, 40.0]
    reynolds = [1.0e5, 2.0e5, 3.0e5, 4.5e5, 7.0e5, 1.0e6]
    rng = np.random.default_rng(7)
    cd = (1.0 + 0.2 * rng.random((5, 6))).round(3).tolist()
    cl = (0.1 * rng.standard_normal((5, 6))).round(3).tolist()
    return aero_file.aero_from_dict({
        "schema": "cable_gallop_ros/aero/2", "name": "tensor", "basis": "total",
        "independence_principle": False, "beta_deg": beta_deg, "reynolds": reynolds,
        "cd": cd, "cl": cl, "valid_beta_deg": [20.0, 40.0], "valid_reynolds": [1.0e5, 1.0e6],
        "hold_below_reynolds": True, "provenance": {"method": "test data"}}, "test")


@pytest.mark.parametrize("which", ["seed_2c", "smooth_cylinder", "tensor"])
def test_reynolds_decomposition_reproduces_the_coefficients(seed_config, which):
    """values(beta, Re)[m] = sum_q a[m, q](beta) P_q(log10 Re_set), Re term included,
    over the table, between its points and below it (held), against :meth:`values`,
    the reading the uniform model uses."""
    sets = {c.name: c for c in seed_config.aero_sets}
    c = _tensor_set() if which == "tensor" else next(
        s for name, s in sets.items() if name.startswith(which))
    rng = np.random.default_rng(3)
    low, high = c.valid_beta
    beta = rng.uniform(low, high, 40) * rng.choice([-1.0, 1.0], 40)
    a, pieces = c.reynolds_decomposition(beta)
    if pieces is None:
        assert not c.has_reynolds
        values = c.values(beta)
        for m in range(4):
            np.testing.assert_allclose(a[:, m, 0], values[m], rtol=0, atol=1e-15)
        return
    lo, hi = c.valid_reynolds
    own = 10.0 ** rng.uniform(math.log10(lo) - 0.5, math.log10(hi), 40)  # set's own Re
    total = own / (np.cos(beta) if c.basis == "normal" else 1.0)
    values = c.values(beta, total)
    y = np.log10(own)
    k = np.clip(np.searchsorted(pieces.breaks, y, side="right") - 1, 0,
                len(pieces.breaks) - 2)
    delta = y - pieces.breaks[k]
    p = np.einsum("qkj,kj->kq", pieces.coefficients[:, k, :], delta[:, None] ** np.arange(4))
    rebuilt = np.einsum("kmq,kq->km", a, p)
    # values() holds a calm set's coefficients below its range (no Reynolds slope there)
    for m, expected in enumerate(values):
        if expected is None:
            continue
        np.testing.assert_allclose(rebuilt[:, m], expected, rtol=0,
                                   atol=1e-12 * max(1.0, np.abs(expected).max()))


# -- the anemometer: one profile definition ------------------------------------------


def _values(**changes):
    from cable_gallop_ros import parameters

    return {p.name: p.default for p in parameters.SCHEMA} | changes


def test_speed_conversion_model_takes_the_models_profile():
    """`speed_conversion: model` converts the anemometer by the stays' own profile: for an
    EN 1991 terrain II model it is the `profile` conversion with the same code, terrain
    and height, to rounding (one definition of V for the model and the anemometer)."""
    from cable_gallop_ros.monitor import MonitorSettings

    by_model = MonitorSettings.from_parameters(
        _values(speed_conversion="model", anemometer_height=62.0),
        {"c11": EN1991_II, "c12": EN1991_II})
    by_code = MonitorSettings.from_parameters(
        _values(speed_conversion="profile", anemometer_height=62.0, wind_code="EN1991",
                terrain_category="II"))
    assert by_model.speed_factor == pytest.approx(by_code.speed_factor, rel=1e-12)
    assert by_model.speed_factor == pytest.approx(
        1.0 / float(EN1991_II.factor(np.array([62.0]))[0]), rel=1e-15)


@pytest.mark.parametrize("profiles, message", [
    ({"c11": EN1991_II, "c12": None}, "c12 were precomputed with a uniform wind"),
    ({"c11": EN1991_II, "c12": WindProfile(code="EN1991", lower_anchorage_height=50.0,
                                           terrain_category="III")}, "different wind"),
    ({}, "no stay"),
])
def test_speed_conversion_model_refuses_stays_without_one_profile(profiles, message):
    from cable_gallop_ros.monitor import MonitorSettings
    from cable_gallop_ros.parameters import ParameterError

    with pytest.raises(ParameterError, match=message):
        MonitorSettings.from_parameters(_values(speed_conversion="model"), profiles)


# -- the arithmetic kept cheap: the same numbers ------------------------------------


def test_interpolation_rows_are_the_barycentric_formula(seed_modes):
    """The rows of ChebyshevGrid.interpolation are the barycentric formula written out
    here (a full pass for the targets on a node), bit for bit, on and off the nodes."""
    grid = seed_modes[0].grid
    nodes = grid.nodes
    targets = np.concatenate([np.random.default_rng(3).uniform(0.0, 1.0, 300), nodes,
                              [0.0, 1.0, 0.5, np.nextafter(0.5, 1.0)]])
    weights = (-1.0) ** np.arange(len(nodes))
    weights[[0, -1]] *= 0.5
    difference = targets[:, None] - nodes[None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        expected = weights / difference
        expected = expected / expected.sum(axis=1, keepdims=True)
    exact = difference == 0.0
    expected[exact.any(axis=1)] = exact[exact.any(axis=1)].astype(float)
    assert np.array_equal(grid.interpolation(targets), expected)


def test_folded_integrals_give_the_shifted_cubics_damping():
    """A piece's damping from the folded integrals (one product per Reynolds interval,
    then the cubic in delta) equals the cubic shifted by delta expanded in powers of r,
    sum_l w_l (D H)[q, l] with w_l = sum_i c_i C(i, l) delta^(i - l), written out here."""
    from cable_gallop_ros.mechanics.span_moments import by_interval, folded

    rng = np.random.default_rng(5)
    q, k, g, x, p = 2, 6, 17, 9, 40
    coefficients = rng.normal(size=(q, k, 4))
    running = rng.normal(size=(g, q, 4, x))
    rows = rng.normal(size=(p, g))
    interval = rng.integers(0, k, p)
    delta = rng.uniform(-0.5, 0.5, p)
    got = by_interval(rows, interval, delta, folded(coefficients, running), x)
    change = np.einsum("pg,gqlx->pqlx", rows, running)
    expected = np.zeros((p, x))
    for piece in range(p):
        c = coefficients[:, interval[piece]]  # (q, i)
        for power in range(4):
            w = sum(c[:, i] * math.comb(i, power) * delta[piece] ** (i - power)
                    for i in range(power, 4))
            expected[piece] += w @ change[piece, :, power]
    assert np.allclose(got, expected, rtol=0, atol=1e-12 * np.abs(expected).max())


def test_a_set_valid_on_no_yaw_piece_changes_nothing(seed_config, galerkin, seed_span):
    """At theta = 20 deg the calibrated set (yaw 29-31 deg) holds nowhere on the span:
    with it the damping is the generic set's alone, to rounding; and a speed asked
    alone (kept between calls) gives the value it gives a fresh evaluator (the batch's
    to rounding), in a fresh array every time."""
    span = seed_span(WindModel(profile=EN1991_II, local_inclination=True))
    c = seed_config
    both = span.damping(galerkin, c.aero_sets, math.radians(20.0),
                        diameter=c.cable.diameter, kinematic_viscosity=c.kinematic_viscosity)
    generic = span.damping(galerkin, c.aero_sets[1:], math.radians(20.0),
                           diameter=c.cable.diameter,
                           kinematic_viscosity=c.kinematic_viscosity)
    speeds = np.linspace(4.0, 40.0, 37)
    expected = generic(speeds)
    assert np.allclose(both(speeds), expected, rtol=1e-13, atol=1e-13 * np.abs(expected).max())
    fresh = span.damping(galerkin, c.aero_sets, math.radians(20.0),
                         diameter=c.cable.diameter, kinematic_viscosity=c.kinematic_viscosity)
    alone = both(speeds[7:8])
    assert np.array_equal(alone, fresh(speeds[7:8]))
    assert np.allclose(alone, both(speeds)[7:8], rtol=1e-13, atol=1e-18)
    alone[...] = 0.0
    assert np.array_equal(both(speeds[7:8]), fresh(speeds[7:8]))
