"""The full wind rose: the symmetry group on direct solves, the one set-up path, and the
adaptive direction table (accuracy at the cliffs, kinks, double nodes, lookups)."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from cable_gallop_ros import aero_file
from cable_gallop_ros.mechanics.aero import AeroCoefficients
from cable_gallop_ros.mechanics.direction_table import (
    ASSESSED,
    JUMP_WIDTH,
    OUTSIDE_AERO_DATA,
    STABLE_TO_LIMIT,
    build_direction_table,
    fold_theta,
)
from cable_gallop_ros.mechanics.directions import NO_SET, stability_problem_at

PHI = math.radians(45.0)  # the seed stay's chord inclination (tables are read with it)
SMOOTH_CYLINDER = aero_file.load_aero(
    __import__("pathlib").Path(__file__).resolve().parent.parent
    / "config" / "aero" / "smooth_cylinder.yaml")


def _wide_unstable_set(scale=0.2):
    """Synthetic set over |beta| 0..60 deg with lift and steep drag: onsets below the
    search limit over most of the rose (theta ~ 37..143 deg and images)."""
    beta = np.radians(np.linspace(0.0, 60.0, 25))
    return AeroCoefficients(
        name="synthetic_wide", beta=beta, drag=scale * (0.1 + 3.0 * np.sin(beta) ** 4),
        lift=scale * 2.0 * np.sin(beta) ** 2, valid_beta=(0.0, float(beta[-1])),
        provenance={},
    )


class Stay:
    """Direct solves of the seed stay with given coefficient sets."""

    def __init__(self, config_, galerkin_, sets):
        self.config, self.galerkin, self.sets = config_, galerkin_, sets
        self.phi = config_.cable.chord_inclination

    def at(self, theta, **kw):
        return stability_problem_at(self.galerkin, self.sets, self.phi,
                                    self.config.speed_factor, theta,
                                    diameter=self.config.cable.diameter, **kw)

    def onset(self, theta, **kw):
        search = self.at(theta, **kw).find_onsets()
        return math.nan if search is None else search.critical_speed

    def table(self, **kw):
        return build_direction_table(self.galerkin, self.sets, self.phi,
                                     self.config.speed_factor,
                                     diameter=self.config.cable.diameter,
                                     damping_speed_step=0.5, **kw)


@pytest.fixture(scope="module")
def seed(seed_config, galerkin, paper_aero):
    """The paper's stay with the calibrated coefficients as the paper applies them (at
    every speed, +/- 3 deg of yaw: the conftest's ``paper_aero``), whose V_cr has the
    steep cliff near theta = 44.96 deg that the table must resolve."""
    return Stay(seed_config, galerkin, (paper_aero,))


@pytest.fixture(scope="module")
def seed_table(seed):
    return seed.table()


# ---------------------------------------------------------------------------
# The symmetry group on direct solves over the full circle


@given(st.floats(min_value=-50.0, max_value=50.0, allow_nan=False))
def test_fold_is_invariant_under_the_group_and_lands_in_the_reduced_range(theta):
    reduced = fold_theta(theta)
    assert 0.0 <= reduced <= 0.5 * math.pi
    for image in (math.pi - theta, theta + math.pi, -theta):
        assert fold_theta(image) == pytest.approx(reduced, abs=1e-9)
    np.testing.assert_allclose(fold_theta(np.array([theta, -theta])), reduced, atol=1e-9)


def _images(count):
    """Grid indices of 180 - theta, theta + 180 and -theta on theta_k = k 360/count."""
    k = np.arange(count)
    return {"180-theta": (count // 2 - k) % count, "theta+180": (k + count // 2) % count,
            "-theta": (-k) % count}


@pytest.mark.parametrize(("kind", "step_deg"), [("wide", 1.5), ("seed", 0.5),
                                                ("shipped", 0.5), ("smooth", 6.0)])
def test_v_cr_is_invariant_under_the_symmetry_group_on_a_whole_direction_table(
    seed_config, galerkin, paper_aero, kind, step_deg
):
    sets = {"wide": [_wide_unstable_set()], "seed": [paper_aero],
            "shipped": list(seed_config.aero_sets), "smooth": [SMOOTH_CYLINDER]}[kind]
    stay = Stay(seed_config, galerkin, sets)
    count = round(360.0 / step_deg)
    theta = np.radians(step_deg) * np.arange(count)
    if kind in ("seed", "shipped"):  # only near the data's sector and its images (fast)
        reduced = np.round(np.degrees(fold_theta(theta)), 6)  # images alike to rounding
        theta = np.where((reduced > 39.0) & (reduced < 51.5), theta, np.nan)
    solves = [None if np.isnan(t) else stay.at(float(t)) for t in theta]
    searches = [None if p is None else p.find_onsets() for p in solves]
    v_cr = np.array([math.nan if s is None else s.critical_speed for s in searches])
    speeds = np.array([8.0, 16.0, 30.0])
    damping = np.array([np.full(3, math.nan) if p is None or not p.assessed else
                        p.least_damping_ratio(speeds) for p in solves])
    finite = np.isfinite(v_cr)
    assert finite.sum() > (0.5 if kind == "wide" else 0.1) * np.sum(~np.isnan(theta))
    for name, image in _images(count).items():
        np.testing.assert_array_equal(np.isnan(v_cr[image]), np.isnan(v_cr), err_msg=name)
        np.testing.assert_array_equal(np.isinf(v_cr[image]), np.isinf(v_cr), err_msg=name)
        np.testing.assert_allclose(v_cr[image][finite], v_cr[finite], rtol=1e-9, err_msg=name)
        np.testing.assert_allclose(damping[image], damping, rtol=1e-9, atol=1e-15,
                                   err_msg=name)
        for k in np.flatnonzero(finite):  # every window, not only the first
            np.testing.assert_allclose(searches[image[k]].windows, searches[k].windows,
                                       rtol=1e-9, err_msg=name)


def test_symmetry_carries_the_seed_data_to_the_other_side_of_the_stay(seed):
    """Data for beta >= 0 now assess theta = 225 and 315 deg (beta = -30 deg) too."""
    design = seed.at(math.radians(45.0))
    for theta_deg in (135.0, 225.0, 315.0):
        other = seed.at(math.radians(theta_deg))
        assert other.assessed and other.set_index == 0
        assert abs(other.beta) == pytest.approx(design.beta, abs=1e-12)
        assert other.find_onsets().critical_speed == pytest.approx(
            design.find_onsets().critical_speed, rel=1e-9)


def test_the_set_up_gives_angles_set_and_speed_range(seed, seed_config, galerkin):
    outside = seed.at(math.radians(20.0))
    assert not outside.assessed and outside.set_index == NO_SET
    assert outside.find_onsets() is None and math.isnan(outside.speed_range[0])
    smooth = Stay(seed_config, galerkin, [SMOOTH_CYLINDER]).at(math.radians(30.0))
    low, high = smooth.speed_range
    nu, b, k_v = 1.5e-5, seed_config.cable.diameter, seed_config.speed_factor
    # It decides from V = 0 (a calm holds its coefficients) up to Re_N = 1e7.
    assert low == 0.0
    assert smooth.held_below == pytest.approx(
        1e4 * nu / (k_v * b * math.cos(smooth.beta)), rel=1e-12)
    assert high == pytest.approx(1e7 * nu / (k_v * b * math.cos(smooth.beta)), rel=1e-12)
    (segment,) = smooth.segments
    assert not segment.problem.affine and segment.coefficients is SMOOTH_CYLINDER
    with pytest.raises(ValueError, match="diameter"):
        stability_problem_at(galerkin, [SMOOTH_CYLINDER], seed.phi, k_v, 0.5)


def test_the_first_valid_set_in_priority_order_decides(seed_config, galerkin, paper_aero):
    wide = _wide_unstable_set()
    stay = Stay(seed_config, galerkin, [paper_aero, wide])
    inside, outside = stay.at(math.radians(45.0)), stay.at(math.radians(30.0))
    assert inside.set_index == 0 and inside.segment_at(20.0).coefficients is paper_aero
    assert outside.set_index == 1 and outside.segment_at(20.0).coefficients is wide
    swapped = Stay(seed_config, galerkin, [wide, paper_aero]).at(math.radians(45.0))
    assert swapped.set_index == 0 and swapped.segment_at(20.0).coefficients is wide


def test_a_set_decides_only_inside_its_reynolds_range(seed_config, galerkin):
    """The shipped calibrated set holds for V 12.56-21.00 m/s (its Reynolds range): below
    and above it the smooth cylinder decides; the speed segments say so, each search
    runs with its segment's set, and the windows join across the boundary."""
    calibrated, smooth = seed_config.aero_sets
    here = Stay(seed_config, galerkin, seed_config.aero_sets).at(math.radians(45.0))
    low, high = calibrated.valid_speed_range(here.beta, seed_config.speed_factor,
                                             seed_config.cable.diameter)
    assert (low, high) == pytest.approx((12.56, 21.0), abs=5e-3)
    assert [(x.low, x.high, x.set_index) for x in here.segments] == [
        (0.0, low, 1), (low, high, 0), (high, pytest.approx(676.58, abs=0.01), 1)]
    assert here.segment_at(low).coefficients is calibrated  # on a boundary: priority
    assert here.segment_at(low - 1e-9).coefficients is smooth
    search = here.find_onsets()
    (window,) = search.windows
    assert window[0] == pytest.approx(15.7, abs=5e-4) and window[1] > high
    assert search.window_sets == ((0, 1),)
    # At 43.5 deg the calibrated set is unstable from below its range: the onset is at the
    # range's lower edge, where it takes over from the stable smooth cylinder.
    cliff = Stay(seed_config, galerkin, seed_config.aero_sets).at(math.radians(43.5))
    point = cliff.find_onsets().critical
    assert point.speed == pytest.approx(low, abs=1e-9) and point.at_set_boundary
    alone = Stay(seed_config, galerkin, [smooth]).at(math.radians(43.5)).find_onsets()
    assert alone.critical_speed > 20.0


# ---------------------------------------------------------------------------
# The adaptive table of the seed stay


def test_seed_table_needs_few_nodes(seed):
    # Its build time is measured by benchmarks/bench_core.py, not asserted here.
    assert len(seed.table().theta) < 400


def test_a_very_light_cable_with_overdamped_branches_builds_its_table(seed_config):
    """At 0.01 kg/m (the lightest accepted) some eigenvalues are real at some directions,
    so the critical branch lists differ in length between nodes: the switch search must
    not index past them."""
    import dataclasses

    from cable_gallop_ros import precompute

    light = dataclasses.replace(
        seed_config, cable=dataclasses.replace(seed_config.cable, mass_per_length=0.01),
        aero_sets=seed_config.aero_sets[1:], aero_paths=seed_config.aero_paths[1:])
    assert light.aero_sets[0].name == "smooth_cylinder"
    model = precompute.build_model(light)
    assert np.isfinite(model.table.critical_speed).any()


SCAN_SECTORS = [(40.0, 50.0), (130.0, 140.0), (220.0, 230.0), (310.0, 320.0),
                (39.8, 40.2), (50.2, 50.5)]


@pytest.mark.parametrize(("start", "stop"), SCAN_SECTORS)
def test_table_interpolation_is_within_tolerance_of_direct_solves(table_reader, seed,
                                                                  seed_table, start, stop):
    theta = np.radians(np.arange(start, stop + 1e-9, 0.01))
    direct = np.array([seed.onset(float(t)) for t in theta])
    looked_up = table_reader(seed_table, PHI, theta)
    np.testing.assert_array_equal(np.isnan(looked_up), np.isnan(direct))
    finite = np.isfinite(direct)
    assert finite.any()
    error = looked_up[finite] - direct[finite]
    allowed = np.maximum(0.02, 1e-3 * direct[finite])
    assert np.all(np.abs(error) <= allowed), f"worst {np.max(np.abs(error)):.4f} m/s"
    assert np.all(error <= allowed)  # never above the direct solve (unsafe) beyond it


def test_seed_table_nodes_are_direct_solves(seed, seed_table):
    table = seed_table
    for k in np.flatnonzero(~table.double_node):
        theta = float(table.theta[k])
        at = seed.at(theta)
        assert table.alpha[k] == pytest.approx(at.alpha, abs=1e-15)
        assert table.beta[k] == pytest.approx(at.beta, abs=1e-15)
        if table.status[k] == OUTSIDE_AERO_DATA:
            assert not at.assessed and table.deciding_set[k] == NO_SET
            assert np.all(np.isnan(table.damping_ratio[k]))
            continue
        search = at.find_onsets()
        assert table.critical_speed[k] == search.critical_speed
        assert table.windows[k] == search.windows
        assert table.deciding_set[k] == at.set_index == 0
        np.testing.assert_array_equal(table.speed_range[k], at.speed_range)
        np.testing.assert_array_equal(table.damping_ratio[k],
                                      at.least_damping_ratio(table.damping_speeds))


def test_seed_table_structure(table_reader, seed_table, seed):
    table = seed_table
    nodes = table.theta
    assert nodes[0] == 0.0 and nodes[-1] == 0.5 * math.pi
    assert np.all(np.diff(nodes) >= 0.0)
    assert set(np.unique(table.status)) == {ASSESSED, OUTSIDE_AERO_DATA}
    # The data's yaw edges 27 and 33 deg are double nodes: outside | assessed.
    edges = [math.asin(math.sin(math.radians(b)) / math.cos(seed.phi)) for b in (27.0, 33.0)]
    doubles = np.flatnonzero(table.double_node)
    assert len(doubles) == 4
    np.testing.assert_allclose(nodes[doubles], np.repeat(edges, 2), atol=1e-12)
    left, right = doubles[0], doubles[1]
    assert table.status[left] == OUTSIDE_AERO_DATA and table.status[right] == ASSESSED
    assert table.critical_speed[right] == pytest.approx(seed.onset(edges[0], set_index=0),
                                                        rel=1e-12)
    # At the double node the assessed value is read; just outside, nothing.
    assert table_reader(table, PHI, edges[0]) == table.critical_speed[right]
    assert math.isnan(table_reader(table, PHI, edges[0] - 1e-6))
    assert math.isnan(table_reader(table, PHI, math.radians(20.0)))
    # Per-node records for the lead's lookups.
    assert table.set_names == (seed.sets[0].name,)
    assert table.speed_range.shape == (len(nodes), 2)
    assert np.all(table.deciding_set[table.assessed] == 0)
    assert np.all(table.deciding_set[~table.assessed] == NO_SET)
    assert np.all(np.isnan(table.damping_ratio[~table.assessed]))


def test_a_node_sits_where_the_critical_branch_switches(seed_table, seed):
    """Near 44.98 deg the onset moves from the w1 branch to the coupled v1-w2 branch:
    the switch node is where both are critical at the same speed."""
    table = seed_table
    switches = np.flatnonzero(np.diff(table.critical_branch) != 0)
    switches = [k for k in switches if table.status[k] == table.status[k + 1] == ASSESSED]
    assert len(switches) == 1
    k = switches[0]
    assert math.degrees(table.theta[k]) == pytest.approx(44.96, abs=0.01)
    # Whichever side the node is on, the other branch is neutral there too.
    search = seed.at(float(table.theta[k])).find_onsets()
    growth = search.critical.branch_growth
    other = table.critical_branch[k + 1] if search.critical.branch == table.critical_branch[
        k] else table.critical_branch[k]
    assert abs(growth[other]) < 1e-9
    # The cliff: V_cr falls by metres per second within a tenth of a degree left of it.
    drop = seed.onset(float(table.theta[k])) - seed.onset(float(table.theta[k]) - 1.7e-3)
    assert drop > 2.0


def test_lookup_between_nodes_is_linear_and_at_nodes_exact(table_reader, seed_table):
    table = seed_table
    k = int(np.flatnonzero(table.status == ASSESSED)[10])
    a, b = table.theta[k], table.theta[k + 1]
    for f in (0.0, 0.25, 0.5, 0.9):
        theta = a + f * (b - a)
        expected = table.critical_speed[k] + f * (table.critical_speed[k + 1]
                                                  - table.critical_speed[k])
        assert table_reader(table, PHI, theta) == pytest.approx(expected, rel=1e-12)
        # The images read the same value.
        for image in (math.pi - theta, theta + math.pi, -theta, theta + 4 * math.pi):
            assert table_reader(table, PHI, image) == pytest.approx(
                table_reader(table, PHI, theta), rel=1e-12)
    batch = table_reader(table, PHI, np.array([[a, b], [0.5 * (a + b), a]]))
    assert batch.shape == (2, 2)
    assert batch[0, 0] == table.critical_speed[k] and batch[0, 1] == table.critical_speed[k + 1]


def test_damping_lookup_reads_the_node_rows(table_reader, seed_table):
    table = seed_table
    k = int(np.flatnonzero(table.status == ASSESSED)[5])
    speeds = table.damping_speeds
    assert table_reader.damping(table, PHI, table.theta[k], speeds[7]) == table.damping_ratio[k, 7]
    middle = 0.5 * (speeds[7] + speeds[8])
    assert table_reader.damping(table, PHI, table.theta[k], middle) == pytest.approx(
        0.5 * (table.damping_ratio[k, 7] + table.damping_ratio[k, 8]), rel=1e-12)
    assert math.isnan(table_reader.damping(table, PHI, table.theta[k], speeds[-1] + 0.1))
    assert math.isnan(table_reader.damping(table, PHI, math.radians(10.0), 5.0))


# ---------------------------------------------------------------------------
# Jumps: set boundaries with a second set, and the search limit


def test_two_sets_meet_at_a_double_node_and_never_mix(table_reader, seed_config, galerkin,
                                                      paper_aero):
    wide = _wide_unstable_set()
    stay = Stay(seed_config, galerkin, [paper_aero, wide])
    table = stay.table()
    assert table.set_names == (paper_aero.name, wide.name)
    same_angle = np.flatnonzero(table.theta[1:] == table.theta[:-1])
    boundaries = [k for k in same_angle if table.deciding_set[k] != table.deciding_set[k + 1]]
    edges = [math.asin(math.sin(math.radians(b)) / math.cos(stay.phi)) for b in (27.0, 33.0)]
    np.testing.assert_allclose(table.theta[boundaries], edges, atol=1e-12)
    for left in boundaries:
        assert {table.deciding_set[left], table.deciding_set[left + 1]} == {0, 1}
        lower = min(table.critical_speed[left], table.critical_speed[left + 1])
        assert table_reader(table, PHI, table.theta[left]) == lower
    # Every node's value comes from its own set alone.
    for k in range(0, len(table.theta), 7):
        direct = stay.onset(float(table.theta[k]), set_index=int(table.deciding_set[k]))
        assert table.critical_speed[k] == direct
    # And the wide set decides (and is exact) outside the seed data.
    for theta_deg in (20.0, 35.0, 60.0, 85.0):
        theta = math.radians(theta_deg)
        assert stay.at(theta).set_index == 1
        looked_up = table_reader(table, PHI, theta)
        direct = stay.onset(theta)
        assert math.isfinite(direct) == (theta_deg > 32.0)
        if math.isfinite(direct):
            assert abs(looked_up - direct) <= max(0.02, 1e-3 * direct)
        else:
            assert looked_up == math.inf


def test_onset_passing_the_search_limit_is_a_double_node(table_reader, seed):
    """With a 10 m/s limit V_cr rises through it left of the cliff and is inf beyond."""
    table = seed.table(max_speed=10.0)
    crossing = [k for k in np.flatnonzero(table.double_node)
                if {table.status[k], table.status[k + 1]} == {ASSESSED, STABLE_TO_LIMIT}
                and table.theta[k] == table.theta[k + 1]]
    assert len(crossing) == 1
    k = crossing[0]
    assert table.critical_speed[k] == pytest.approx(10.0, abs=0.01)
    assert table.critical_speed[k + 1] == math.inf
    assert table_reader(table, PHI, table.theta[k]) == table.critical_speed[k]
    beyond = float(table.theta[k]) + 2 * JUMP_WIDTH
    assert table_reader(table, PHI, beyond) == math.inf
    assert seed.at(beyond).find_onsets(10.0).windows == ()
    assert seed.at(float(table.theta[k]) - 2 * JUMP_WIDTH).find_onsets(10.0).windows
