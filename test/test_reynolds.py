"""Reynolds-number data: speeds where a set is valid, the nonlinear force against the
linear model, onsets and windows with speed-dependent damping, and what the generic
smooth-cylinder set predicts for the paper's stay (the numbers quoted in
doc/aerodynamics.md)."""

import math
from pathlib import Path

import numpy as np
import pytest

from cable_gallop_ros import aero_file
from cable_gallop_ros.mechanics import aero
from cable_gallop_ros.mechanics.aero import AeroCoefficients
from cable_gallop_ros.mechanics.direction_table import ASSESSED, build_direction_table
from cable_gallop_ros.mechanics.directions import stability_problem_at
from cable_gallop_ros.mechanics.stability import (
    LADDER_START,
    SPEED_LADDER_RATIO,
    StabilityProblem,
    routh_hurwitz_unstable,
)

SMOOTH_CYLINDER = aero_file.load_aero(
    Path(__file__).resolve().parent.parent / "config" / "aero" / "smooth_cylinder.yaml")
NU = 1.5e-5

# What the smooth-cylinder set predicts for the paper's stay (4 modes, k_v = 1.6): the
# unstable window [V_from, V_to] [m/s] at each reduced wind angle theta [deg], and the
# mode that dominates the critical mode. doc/aerodynamics.md quotes these numbers.
SMOOTH_CYLINDER_WINDOWS = {
    0.0: ((17.58, 25.20), "w1"),
    15.0: ((17.91, 25.56), "w2"),
    30.0: ((18.85, 26.63), "w2"),
    45.0: ((20.41, 28.31), "w2"),
    60.0: ((22.37, 30.78), "v1"),
    75.0: ((24.14, 34.15), "v1"),
    90.0: ((24.89, 35.52), "v1"),
}
# The drag crisis of the set: where 2 cd_N + Re_N dcd_N/dRe_N < 0 (negative along-wind
# damping of the section), from the tabulated curve.
CRISIS_RANGE = (2.0e5, 5.0e5)


def _at(seed_config, galerkin, theta_deg, sets=(SMOOTH_CYLINDER,), **kw):
    return stability_problem_at(galerkin, list(sets), seed_config.cable.chord_inclination,
                                seed_config.speed_factor, math.radians(theta_deg),
                                diameter=seed_config.cable.diameter, **kw)


def _problem(at):
    """The stability problem of a direction where one set decides at every speed."""
    (segment,) = at.segments
    return segment.problem


# ---------------------------------------------------------------------------
# Where a set is valid, in speed


def test_reynolds_box_maps_to_reference_speeds_in_both_bases():
    total = AeroCoefficients(
        name="t", beta=np.radians([0.0, 40.0]), drag=np.ones((2, 2)), lift=np.zeros((2, 2)),
        valid_beta=(0.0, math.radians(40.0)), provenance={}, reynolds=np.array([1e4, 1e6]),
        valid_reynolds=(2e4, 8e5), basis="total", kinematic_viscosity=1.4e-5)
    k_v, b, beta = 1.6, 0.16, math.radians(30.0)
    # The set's own viscosity, unless the cable's air gives one.
    assert total.valid_speed_range(beta, k_v, b) == pytest.approx(
        (2e4 * 1.4e-5 / (k_v * b), 8e5 * 1.4e-5 / (k_v * b)), rel=1e-14)
    assert total.valid_speed_range(beta, k_v, b, 1.6e-5) == pytest.approx(
        (2e4 * 1.6e-5 / (k_v * b), 8e5 * 1.6e-5 / (k_v * b)), rel=1e-14)
    low, high = SMOOTH_CYLINDER.valid_speed_range(beta, k_v, b)
    assert SMOOTH_CYLINDER.basis == "normal" and SMOOTH_CYLINDER.hold_below_reynolds
    # It holds its coefficients in a calm: it decides from V = 0 and holds below Re_N 1e4.
    assert low == 0.0
    assert SMOOTH_CYLINDER.held_below_speed(beta, k_v, b) == pytest.approx(
        1e4 * NU / (k_v * b * math.cos(beta)), rel=1e-14)
    assert high == pytest.approx(1e7 * NU / (k_v * b * math.cos(beta)), rel=1e-14)
    seed_like = AeroCoefficients(name="s", beta=np.radians([27.0, 33.0]), drag=[0.2, 0.4],
                                 lift=[0.0, 0.0], valid_beta=np.radians([27.0, 33.0]),
                                 provenance={})
    assert seed_like.valid_speed_range(beta, k_v, b) == (0.0, math.inf)


def test_onsets_are_searched_only_where_the_set_is_valid(seed_config, galerkin):
    """Up to the top of the set's Reynolds range; from V = 0, as the set holds its
    coefficients below its lowest Re (a calm)."""
    at = _at(seed_config, galerkin, 45.0)
    search = at.find_onsets(150.0)
    assert search.search_range == (0.0, 150.0) == (at.speed_range[0], 150.0)
    per = NU / (seed_config.speed_factor * seed_config.cable.diameter * math.cos(at.beta))
    assert at.held_below == pytest.approx(1e4 * per)
    assert at.speed_range[1] == pytest.approx(1e7 * per)
    narrow = _at(seed_config, galerkin, 45.0, kinematic_viscosity=4e-5)  # thick air: Re small
    assert narrow.held_below > at.held_below


# ---------------------------------------------------------------------------
# The nonlinear force and the linear model agree, Re included


@pytest.mark.parametrize(("theta_deg", "speed"), [(0.0, 20.0), (45.0, 24.0), (70.0, 12.0),
                                                  (225.0, 24.0)])
def test_projected_nonlinear_force_linearises_to_the_model_damping(
    seed_config, seed_modes, galerkin, theta_deg, speed
):
    """Modal damping from finite differences of the span-integrated nonlinear force (as a
    vibration simulator would use it) equals the stability problem's damping."""
    c = seed_config
    at = _at(c, galerkin, theta_deg)
    n = aero.horizontal_wind_local(math.radians(theta_deg), c.cable.chord_inclination)
    u = c.speed_factor * speed
    omega0 = c.cable.reference_frequency
    in_plane, out_of_plane = seed_modes
    grid = in_plane.grid
    shapes = np.array([in_plane.shapes[0], in_plane.shapes[1], out_of_plane.shapes[0],
                       out_of_plane.shapes[1]])  # model order v1, v2, w1, w2
    families = galerkin.families

    def modal_force(q_dot):
        velocity = np.zeros((len(grid.nodes), 2))
        for shape, family, rate in zip(shapes, families, q_dot):
            velocity[:, family] += omega0 * rate * shape  # q' in nondimensional time
        f = aero.nonlinear_force(n, velocity, u, SMOOTH_CYLINDER, c.air_density,
                                 c.cable.diameter, NU)
        return np.array([grid.integrate(shape * f[:, family])
                         for shape, family in zip(shapes, families)]) / (
            c.cable.mass_per_length * omega0**2)

    step = 1e-6 * u / omega0
    fd = np.column_stack([(modal_force(step * e) - modal_force(-step * e)) / (2 * step)
                          for e in np.eye(4)])
    state = _problem(at).state_matrices(speed)[0]
    aero_damping = -galerkin.mass @ state[4:, 4:] - galerkin.structural_damping
    np.testing.assert_allclose(-fd, aero_damping, rtol=0,
                               atol=1e-6 * np.max(np.abs(aero_damping)))
    # The Re term is part of it: without it the damping would differ markedly.
    if 17.0 < speed < 26.0:  # in the crisis
        values = SMOOTH_CYLINDER.values(at.beta, u * c.cable.diameter / NU)
        no_re = aero.damping_matrix_from_values(at.alpha, at.beta, *values[:4])
        without = u * galerkin.aero_damping(no_re, at.beta)
        assert np.max(np.abs(without - aero_damping)) > 0.2 * np.max(np.abs(aero_damping))


# ---------------------------------------------------------------------------
# Onsets with speed-dependent damping


def _scan_windows(problem, low, high, count=4001):
    speeds = np.linspace(low, high, count)
    unstable = problem.growth_rate(speeds) > 0.0
    return speeds[1:][np.diff(unstable.astype(int)) != 0]


@pytest.mark.parametrize("theta_deg", [0.0, 45.0, 90.0, 135.0])
def test_speed_dependent_windows_agree_with_a_fine_scan(seed_config, galerkin, theta_deg):
    at = _at(seed_config, galerkin, theta_deg)
    search = at.find_onsets(60.0)
    low, high = search.search_range
    edges = _scan_windows(_problem(at), low, high)
    found = [e for w in search.windows for e in w if math.isfinite(e)]
    assert len(found) == len(edges) == 2
    np.testing.assert_allclose(found, edges, atol=(high - low) / 4000 * 1.01)
    # Each edge is a zero of the growth rate (Brent to 1e-9 m/s).
    for edge in found:
        below, above = _problem(at).growth_rate([edge - 1e-7, edge + 1e-7])
        assert below * above < 0.0


def _ladder(problem, top=150.0):
    low, high = problem.speed_range[0], min(problem.speed_range[1], top)
    low = low if low > 0.0 else min(LADDER_START, 0.5 * high)  # as the search starts
    count = int(np.ceil(np.log(high / low) / np.log(SPEED_LADDER_RATIO))) + 1
    return np.minimum(low * SPEED_LADDER_RATIO ** np.arange(count), high)


def test_routh_hurwitz_signs_equal_the_eigenvalue_signs_on_the_ladders(seed_config, galerkin):
    """The ladder's stability test (Routh-Hurwitz, eigenvalues where it is too close to
    call) against the growth rate itself, on every ladder speed of 46 directions."""
    speeds_seen, uncertain, closest = 0, 0, math.inf
    for theta_deg in np.linspace(0.0, 90.0, 46):
        problem = _problem(_at(seed_config, galerkin, theta_deg))
        speeds = _ladder(problem)
        growth = problem.growth_rate(speeds)
        unstable, certain = routh_hurwitz_unstable(problem.state_matrices(speeds))
        np.testing.assert_array_equal(unstable[certain], growth[certain] > 0.0)
        np.testing.assert_array_equal(problem.unstable(speeds), growth > 0.0)
        speeds_seen += len(speeds)
        uncertain += int(np.sum(~certain))
        closest = min(closest, float(np.min(np.abs(growth[certain]))))
    assert speeds_seen > 20000
    assert uncertain < 0.01 * speeds_seen  # the eigenvalue fallback stays rare
    assert closest < 1e-6  # ... and speeds close to a crossing were decided by the test


def test_a_wrong_ladder_sign_is_caught_by_the_eigenvalue_guard(seed_config, galerkin,
                                                               monkeypatch):
    at = _at(seed_config, galerkin, 45.0)
    expected = at.find_onsets().windows
    true_unstable = StabilityProblem.unstable

    def one_flipped(self, speeds):
        unstable = true_unstable(self, speeds)
        unstable[len(unstable) // 8] ^= True  # deep in the stable range (about 1.3 m/s)
        return unstable

    monkeypatch.setattr(StabilityProblem, "unstable", one_flipped)
    assert at.find_onsets().windows == expected


@pytest.mark.parametrize("theta_deg", sorted(SMOOTH_CYLINDER_WINDOWS))
def test_smooth_cylinder_windows_for_the_paper_stay(seed_config, galerkin, theta_deg):
    (v_from, v_to), mode = SMOOTH_CYLINDER_WINDOWS[theta_deg]
    at = _at(seed_config, galerkin, theta_deg)
    search = at.find_onsets()
    assert len(search.windows) == 1
    assert search.windows[0] == pytest.approx((v_from, v_to), abs=0.005)
    q2 = np.abs(search.critical.modal_vector) ** 2
    assert galerkin.labels[int(np.argmax(q2))] == mode
    # The mechanism: both edges lie in the drag crisis of the data, where the section's
    # along-wind damping 2 cd_N + Re_N dcd_N/dRe_N is near zero and negative between them.
    per_speed = seed_config.speed_factor * seed_config.cable.diameter * math.cos(at.beta) / NU
    for speed in search.windows[0]:
        assert CRISIS_RANGE[0] < speed * per_speed < CRISIS_RANGE[1]
    # The edges quoted in the docs: Re_N ~ 3.0e5 and 4.15..4.3e5.
    assert 2.95e5 < v_from * per_speed < 3.05e5
    assert 4.1e5 < v_to * per_speed < 4.35e5
    middle = 0.5 * (v_from + v_to) * per_speed / math.cos(at.beta)  # total Re
    values = SMOOTH_CYLINDER.values(0.0, middle * math.cos(at.beta))
    assert 2.0 * values.drag + values.drag_reynolds < 0.0


def test_smooth_cylinder_crisis_range_is_where_the_section_damping_is_negative():
    re_normal = np.geomspace(1e4, 1e7, 2001)
    values = SMOOTH_CYLINDER.values(0.0, re_normal)  # beta = 0: normal = total
    negative = re_normal[2.0 * values.drag + values.drag_reynolds < 0.0]
    assert negative.min() > CRISIS_RANGE[0] and negative.max() < CRISIS_RANGE[1]


@pytest.fixture(scope="module")
def smooth_table(seed_config, galerkin):
    return build_direction_table(galerkin, [SMOOTH_CYLINDER],
                                 seed_config.cable.chord_inclination,
                                 seed_config.speed_factor,
                                 diameter=seed_config.cable.diameter, damping_speed_step=0.5)


def test_smooth_cylinder_table_over_the_rose(table_reader, seed_config, galerkin, smooth_table):
    table = smooth_table
    assert np.all(table.status == ASSESSED)
    assert np.all([len(w) == 1 and math.isfinite(w[0][1]) for w in table.windows])
    # The lowest onset of the rose: wind normal to the cable plane (theta = 0).
    least = int(np.argmin(table.critical_speed))
    assert table.theta[least] == 0.0
    assert table.critical_speed[least] == pytest.approx(SMOOTH_CYLINDER_WINDOWS[0.0][0][0],
                                                        abs=0.005)
    assert np.max(table.critical_speed) == pytest.approx(SMOOTH_CYLINDER_WINDOWS[90.0][0][0],
                                                         abs=0.005)
    # Interpolation against direct solves on a coarse scan of the whole rose.
    theta = np.radians(np.arange(0.0, 360.0, 2.75))
    direct = np.array([_at(seed_config, galerkin, math.degrees(t)).find_onsets().critical_speed
                       for t in theta])
    looked_up = table_reader(table, seed_config.cable.chord_inclination, theta)
    assert np.all(np.abs(looked_up - direct) <= np.maximum(0.02, 1e-3 * direct))


def test_damping_rows_cover_the_calm_with_held_coefficients(smooth_table):
    """The set holds its coefficients below its lowest Reynolds number: every row is
    known from V = 0, where the damping is the structural one, rising from there."""
    table = smooth_table
    assert np.all(table.speed_range[:, 0] == 0.0)
    for k in (0, len(table.theta) // 2, len(table.theta) - 1):
        assert np.all(np.isfinite(table.damping_ratio[k]))
        assert table.damping_ratio[k, 0] == pytest.approx(0.0008, rel=1e-9)  # V = 0
        calm = table.damping_speeds <= table.held_below[k]
        assert calm.sum() >= 2 and np.all(np.diff(table.damping_ratio[k, calm]) > 0.0)
        below = np.zeros_like(calm)
        # Negative least damping exactly inside the window.
        (v_from, v_to), = table.windows[k]
        inside = (table.damping_speeds > v_from) & (table.damping_speeds < v_to)
        outside = ~below & ~inside & ((table.damping_speeds < v_from - 0.01)
                                      | (table.damping_speeds > v_to + 0.01))
        assert np.all(table.damping_ratio[k, inside] < 0.0)
        assert np.all(table.damping_ratio[k, outside] > 0.0)


def test_priority_order_puts_the_calibrated_set_first(seed_config, galerkin):
    sets = (seed_config.aero, SMOOTH_CYLINDER)
    design = _at(seed_config, galerkin, 45.0, sets=sets)
    aside = _at(seed_config, galerkin, 60.0, sets=sets)
    assert design.set_index == 0 and design.problem_at(15.7).affine
    assert not design.problem_at(5.0).affine  # below its Reynolds range: the generic set
    assert aside.set_index == 1 and not _problem(aside).affine
    assert design.find_onsets().critical_speed == pytest.approx(15.7, abs=5e-4)
    assert aside.find_onsets().windows[0] == pytest.approx(SMOOTH_CYLINDER_WINDOWS[60.0][0],
                                                           abs=0.005)
