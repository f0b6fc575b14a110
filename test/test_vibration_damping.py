"""Damping and frequencies without bias (issue 21, item 5): SSI-cov against the truth of
many independent records, its stated uncertainty's coverage, a cross-check against an
independent SSI-cov implementation (strid), the tension's coverage in 1 h and 3 h
windows, and the flag on a negative damping estimate.

The tests use synthetic records of known modes (vibration_support: the exact
response of linear modes under white excitation, with the aerodynamic coupling that
puts v1 into the out-of-plane signal beside w2). The study on the simulator's records of
the paper's stay, whose figures doc/vibration-method.md shows, is a script
(benchmarks/study_vibration_damping.py, minutes per case); one short record of it runs
here."""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from vibration_support import record, stay_modes

from cable_gallop_ros import config
from cable_gallop_ros.mechanics.catenary import solve_static
from cable_gallop_ros.vibration import identify as idm
from cable_gallop_ros.vibration.health import checked_tension, damping_flag, negative_damping
from cable_gallop_ros.vibration.stay import StayModel
from cable_gallop_ros.vibration.tension import tensions
from cable_gallop_ros.vibration_bags import VIBRATION_PRESETS, stay_config

ROOT = Path(__file__).resolve().parent.parent
SEED = ROOT / "config" / "cables" / "seed_2c.yaml"
RATE = 2.0
RECORDS = 10
#: (damping ratio of every mode, tension factor): both damping levels, both tensions
CASES = ((0.003, 1.0), (0.01, 0.93))


@pytest.fixture(scope="module")
def design():
    return StayModel.build(config.load_cable(SEED))


def true_stay(tension_factor: float) -> StayModel:
    recipe = dataclasses.replace(VIBRATION_PRESETS["calm"], tension_factor=tension_factor)
    return StayModel.build(stay_config(recipe))


@pytest.fixture(scope="module")
def studied(design):
    """(zeta, tension factor) -> (true stay, [the modes identified in each 3 h record])."""
    out = {}
    for case, (zeta, factor) in enumerate(CASES):
        truth = true_stay(factor)
        modes = stay_modes(truth.frequencies_hz(), zeta)
        found = []
        for seed in range(RECORDS):
            a2, a3 = record(1000 * case + seed, modes, 10800.0, RATE)
            found.append(idm.identify_modes(a2, a3, RATE, design.frequencies_hz()))
        out[(zeta, factor)] = (truth, found)
    return out


@pytest.mark.parametrize("case", CASES)
def test_median_damping_is_within_20_percent_and_sigma_covers_about_68_percent(studied,
                                                                                case):
    """Over 10 independent 3 h records per case, every mode: the median identified
    damping within +/-20 % of the truth, every mode identified in at least 9, the
    stated sigma covering the truth in at least 40 % of them for every mode (a sigma too
    small is the dangerous side) and in 50-85 % of them pooled over the modes (about 68 %
    expected; 10 records give one mode's fraction to about +/-15 %, the pooled one to
    about +/-8 %); no negative estimate. The members of the resonant pair, taken from
    their own direction's model, state a conservative sigma (30 other records of each case,
    benchmarks/study_synthetic_coverage.py: w2 covered in 0.77 and 0.81 of them), so one may
    cover all 10. Random decrement, used before, read 0.30 % at 0.12-0.28 % in medians on
    the simulator's records."""
    zeta, _ = case
    truth, found = studied[case]
    coverage = {}
    for label in truth.labels:
        estimates = [m[label] for m in found if m[label].identified]
        assert len(estimates) >= RECORDS - 1, (label, [m[label].reason for m in found])
        values = np.array([e.damping_ratio for e in estimates])
        sigmas = np.array([e.damping_sigma for e in estimates])
        assert abs(np.median(values) / zeta - 1.0) <= 0.2, (label, values)
        assert np.all(values > 0.0), (label, values)
        coverage[label] = float(np.mean(np.abs(values - zeta) <= sigmas))
        assert coverage[label] >= 0.4, (label, coverage)
    pooled = np.mean(list(coverage.values()))
    assert 0.5 <= pooled <= 0.85, coverage


@pytest.mark.parametrize("case", CASES)
def test_frequencies_are_unbiased_and_covered(studied, case):
    """The identified frequencies of the same records: within 2 sigma of the truth on
    average (no bias) and covered by sigma in about 68 % of them over all modes."""
    truth, found = studied[case]
    z = []
    for label, f_true in truth.frequencies_hz().items():
        e = [m[label] for m in found if m[label].identified]
        z.extend((x.frequency - f_true) / x.frequency_sigma for x in e)
    z = np.array(z)
    assert abs(np.mean(z)) < 2.0 / math.sqrt(len(z)) * np.std(z) + 0.3
    assert 0.5 <= np.mean(np.abs(z) <= 1.0) <= 0.9, z


def _tension_z(design: StayModel, truth: StayModel, found: dict) -> float | None:
    """(identified - true mean tension) / its sigma from a window's w modes, or None."""
    w = {k: e for k, e in found.items() if k[0] == "w" and e.identified}
    estimate, _ = checked_tension(design, {k: e.frequency for k, e in w.items()},
                                  {k: e.frequency_sigma for k, e in w.items()})
    if estimate is None:
        return None
    true_tension = tensions(solve_static(truth.config.cable))["mean"]
    return (estimate.tension - true_tension) / estimate.tension_sigma


@pytest.mark.parametrize("window", [3600.0, 10800.0])
def test_tension_sigma_covers_the_truth_in_1_h_and_3_h_windows(design, studied, window):
    """The tension of each window (w1 and w2 of the records of both tensions): its
    stated sigma covers the true mean tension in about 68 % of the windows (with 1 h
    windows the Welch frequencies, biased by v1 beside w2, put the tension 4.3 sigma
    off on the simulator's calm record)."""
    z = []
    for case, (zeta, factor) in enumerate(CASES):
        truth, found = studied[(zeta, factor)]
        if window == 10800.0:
            z.extend(_tension_z(design, truth, m) for m in found)
            continue
        modes = stay_modes(truth.frequencies_hz(), zeta)
        n = int(window * RATE)
        for seed in range(4):
            a2, a3 = record(1000 * case + seed, modes, 10800.0, RATE)
            for start in range(0, len(a2) - n + 1, n):
                z.append(_tension_z(design, truth, idm.identify_modes(
                    a2[start:start + n], a3[start:start + n], RATE, design.frequencies_hz())))
    z = np.array([x for x in z if x is not None])
    assert len(z) >= 16
    coverage = float(np.mean(np.abs(z) <= 1.0))
    assert 0.5 <= coverage <= 0.9, (coverage, z)
    assert abs(np.median(z)) < 0.6, z


def test_the_subspace_poles_agree_with_an_independent_implementation():
    """strid (Froseth's SSI-cov, its own Hankel products and its own A from the shifted
    Toeplitz matrix) and this module's correlations, SVD and shift invariance give the
    same poles at the same order and block rows: frequencies to 3e-4 relative and
    damping ratios to 10 % of themselves (the two A estimators differ), a tenth of
    their standard uncertainties in this 1 h record (1e-3 and some 30 %)."""
    strid = pytest.importorskip("strid")
    frequencies = {"v1": 0.1673, "v2": 0.2398, "w1": 0.0847, "w2": 0.1692}
    a2, a3 = record(5, stay_modes(frequencies, 0.005), 3600.0, RATE)
    y = idm.detrended(np.vstack([a2, a3]))
    rows, order = 32, 8
    sums, counts = idm.correlation_sums(y, None, 2 * rows, 1)
    u, s = idm.toeplitz_svd(sums.sum(axis=0) / counts.sum(axis=0)[:, None, None], rows)
    f, zeta, _ = idm.state_poles(u, s, 2, order, RATE)
    a, *_ = strid.CovarianceDrivenStochasticSID(y, RATE).perform(order, rows)
    mu = np.linalg.eigvals(a)
    lam = np.log(mu[mu.imag > 0.0]) * RATE
    f_ref, zeta_ref = np.abs(lam) / (2.0 * math.pi), -lam.real / np.abs(lam)
    mine, theirs = np.argsort(f), np.argsort(f_ref)
    np.testing.assert_allclose(f[mine], f_ref[theirs], rtol=3e-4)
    np.testing.assert_allclose(zeta[mine], zeta_ref[theirs], rtol=0.1)
    # and each is one of the simulated modes, within 3 of the efficient sigma
    for label, x in frequencies.items():
        assert np.min(np.abs(f - x)) < 3.0 * math.sqrt(0.005 * x / (2 * math.pi * 3600.0)), label


def test_correlation_sums_skip_the_gaps():
    """With a gap, the correlations are those of the sample pairs that avoid it: equal
    to a direct sum over such pairs."""
    rng = np.random.default_rng(3)
    y = rng.standard_normal((2, 500))
    valid = np.ones(500, bool)
    valid[200:260] = False
    y[:, ~valid] = 0.0
    sums, counts = idm.correlation_sums(y, valid, 10, 4)
    for k in (0, 3, 10):
        pairs = [t for t in range(500 - k) if valid[t] and valid[t + k]]
        direct = sum(np.outer(y[:, t + k], y[:, t]) for t in pairs)
        np.testing.assert_allclose(sums[:, k].sum(axis=0), direct, atol=1e-9)
        assert counts[:, k].sum() == len(pairs)


def test_a_negative_damping_estimate_of_a_stable_stay_is_flagged(design):
    """A negative estimate where the model predicts the mode stable is flagged, never a
    plain damping ratio; where the model predicts it unstable (a growing response) it is
    kept; without an assessed wind it is flagged too. The flagged value is not
    published and not pooled, but it enters the trend with its value (leaving it out
    would bias the mean up)."""
    stable = design.modal_state(5.0, math.radians(47.0))
    assert stable.assessed and stable.damping_ratio["v1"] > 0.0
    estimate = idm.ModeEstimate("v1", True, 0.1673, 1e-5, -2e-4, 3e-4, 50.0, 5e-4, 12,
                                groups=8)
    flag = damping_flag(estimate, stable)
    assert "negative estimate -0.020 +/- 0.030 %" in flag and "(stable)" in flag
    assert not dataclasses.replace(estimate, damping_flag=flag).damping_usable
    assert negative_damping(-2e-4, 3e-4, -1e-4, True) == ""  # predicted unstable: kept
    assert "no assessed wind" in negative_damping(-2e-4, 3e-4, math.nan, False)
    assert negative_damping(2e-4, 3e-4, 1e-3, True) == ""


def test_the_simulator_study_on_one_short_record():
    """The study of doc/vibration-method.md (benchmarks/study_vibration_damping.py: 10
    records of 3 h per case of the simulated paper's stay, minutes per case) on one record
    of 1 h of the 1 % healthy case, through the same function: the truth is the linear
    model's damping at the recipe's wind, above the structural 1 % (the drag of the calm
    wind damps every mode); the modes outside the resonant pair (v2, w1) are identified
    within 3 sigma of it, and the tension of the window within 3 sigma of the simulated
    stay's."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "study_vibration_damping", ROOT / "benchmarks" / "study_vibration_damping.py")
    study = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = study  # its dataclass looks its module up
    spec.loader.exec_module(study)
    result = study.study_case(0.01, 1.0, [100], 3600.0, 1000.0)
    assert result.records == 1 and set(result.truth) == {"v1", "v2", "w1", "w2"}
    assert all(0.01 < zeta < 0.03 for zeta in result.truth.values()), result.truth
    for label in ("v2", "w1"):
        (value, sigma), = result.estimates[label]
        assert abs(value - result.truth[label]) <= 3.0 * sigma, (label, value, sigma)
    z, = result.tension_z[3600.0]
    assert abs(z) <= 3.0, z
    rows = {row[0]: row for row in study.mode_rows(result)}
    assert rows["w1"][2] == 1 and math.isclose(rows["w1"][1], 100 * result.truth["w1"])


def test_a_model_order_never_exceeds_what_the_block_rows_hold():
    """One direction at 1 Hz has 32 block rows: its orders stop at 31 x 1 (an order above
    would repeat the model of order 31 and count as stable at every order); two
    directions keep the orders up to max_order."""
    modes = stay_modes({"v1": 0.1673, "w1": 0.0847}, 0.01)
    a2, a3 = record(7, modes, 3600.0, 1.0)
    y = idm.detrended(np.vstack([a2, a3]))
    rows = 32
    sums, counts = idm.correlation_sums(y, None, 2 * rows, 8)
    settings = idm.IdentificationSettings()
    one = idm.ssi_cov(sums.sum(0)[:, :1, :1] / counts.sum(0)[:, None, None], rows, 1.0,
                      settings)
    both = idm.ssi_cov(sums.sum(0) / counts.sum(0)[:, None, None], rows, 1.0, settings)
    assert len(one.orders) and one.orders.max() <= rows - 1
    assert both.orders.max() > rows - 1
