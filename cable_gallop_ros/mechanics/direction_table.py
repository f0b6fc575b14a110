"""The adaptive table of V_cr and damping over the reduced wind angle, built once per model.

Symmetry (:mod:`.directions`) makes the table cover the *reduced angle* theta_r =
fold(theta) in [0, 90] deg. The table is adaptive (:func:`build_direction_table`):
nodes are added where V_cr changes fast, a node is put at every switch of the critical
eigen-branch (a kink of V_cr), and a jump of V_cr (a window appearing, the search limit,
a set boundary) is a *double node*: two consecutive nodes at the same angle holding the
values just left and just right of it. A segment is accepted when the value at its
midpoint, solved directly, is within tolerance of the linear interpolation; the midpoint
is kept as a node, so the accepted error bound applies to twice the final spacing.
Every node is set up by :func:`.directions.stability_problem_at`. The one reader of the
table is :class:`margin.MarginEvaluator` (fold, locate, interpolate; at a double node
the conservative copy).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .aero import AeroCoefficients, horizontal_wind_local, wind_angles
from .angles import HALF_PI, wrap_two_pi
from .directions import (
    DirectionProblem,
    as_coefficient_sets,
    stability_problem_at,
    yaw_set_indices,
)
from .galerkin import GalerkinModel
from .sector_wind import SectorSpans
from .span_wind import SpanWind
from .stability import DEFAULT_MAX_SPEED, OnsetSearch

ASSESSED = 0  # V_cr found below the search limit
OUTSIDE_AERO_DATA = 1  # no coefficient set valid at this yaw angle (or at any speed)
STABLE_TO_LIMIT = 2  # assessed, no onset up to the search limit (V_cr = inf)

STATUS_TEXT = {
    ASSESSED: "assessed",
    OUTSIDE_AERO_DATA: "not assessed: yaw angle outside the aerodynamic data's validity range",
    STABLE_TO_LIMIT: "assessed: no onset below the search limit",
}

DEFAULT_MAX_STEP_DEG = 1.0  # largest node spacing of the adaptive table [deg]
DEFAULT_TOLERANCE = 0.01  # m/s, interpolation tolerance at segment midpoints
DEFAULT_RELATIVE_TOLERANCE = 5e-4  # of V_cr, the same (whichever is larger)
MAX_SOLVES = 20_000  # direct solves of one table: beyond, the tolerance cannot be met
JUMP_WIDTH = 1e-8  # rad: nodes closer than this form a double node (a jump)
SWITCH_TOLERANCE = 1e-10  # rad: location of a critical-branch switch


@dataclass(frozen=True)
class DirectionTable:
    """V_cr and the least damping ratio over the reduced wind angle theta_r in [0, 90] deg.

    Node k sits at ``theta_reduced[k]``; the angles are non-decreasing, the first is 0
    and the last pi/2. A *double node* is two consecutive nodes at the same angle: the
    first holds the values just left of a jump, the second those just right of it
    (read the lower V_cr there). Any theta is read at fold(theta) (:func:`fold_theta`;
    the reader is :class:`margin.MarginEvaluator`).

    Attributes:
        theta_reduced: node angles theta_r [rad].
        alpha, beta: wind angles at each node [rad] (beta >= 0 on the reduced range).
        status: ASSESSED, OUTSIDE_AERO_DATA or STABLE_TO_LIMIT per node.
        critical_speed: V_cr [m/s] per node; nan where not assessed, inf where stable
            to the top of the searched range.
        deciding_set: index of the first coefficient set valid at the node's yaw angle,
            :data:`.directions.NO_SET` if none (which set decides at a speed: ``segments``).
        speed_range: (N, 2) reference speeds [V_lo, V_hi] [m/s] at which the node is
            assessed (its speed segments without a gap; nan where none).
        critical_branch: eigen-branch of the onset (frequency rank, see
            :class:`stability.CriticalPoint`), -1 where there is no onset.
        windows: per node, the unstable windows ((V_from, V_to), ...) [m/s] up to the
            search limit (V_to = inf: unstable at the limit).
        segments: per node, the speed segments ((V_lo, V_hi, set index), ...) [m/s] of
            the sets deciding there (see :class:`DirectionProblem`).
        held_below: per node, the speed [m/s] below which the deciding set's coefficients
            are held (its calm range, ``hold_below_reynolds``); 0 where none.
        max_speed: search limit of the onsets [m/s].
        damping_speeds: reference speeds V [m/s] of the damping rows (uniform from 0).
        damping_ratio: least modal damping ratio [-], shape (nodes, speeds); nan where not
            assessed or outside the node's valid speed range.
        set_names: names of the coefficient sets, in priority order.
        tolerance, relative_tolerance: interpolation tolerance the table was built to:
            max(tolerance [m/s], relative_tolerance V_cr) at every tested midpoint.
    """

    theta_reduced: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    status: np.ndarray
    critical_speed: np.ndarray
    deciding_set: np.ndarray
    speed_range: np.ndarray
    critical_branch: np.ndarray
    windows: tuple[tuple[tuple[float, float], ...], ...]
    max_speed: float
    damping_speeds: np.ndarray
    damping_ratio: np.ndarray
    set_names: tuple[str, ...]
    tolerance: float
    relative_tolerance: float
    segments: tuple[tuple[tuple[float, float, int], ...], ...] = ()
    held_below: np.ndarray | None = None

    @property
    def window_top(self) -> np.ndarray:
        """Top [m/s] of each node's last unstable window: V_cr to it is the hull of the
        unstable speeds (inf: unstable at the search limit; inf too where there is no
        window, so that no speed lies above one)."""
        return np.array([w[-1][1] if w else math.inf for w in self.windows], dtype=float)

    @property
    def theta(self) -> np.ndarray:
        """Node angles theta_r [rad] (the reduced angle, in [0, pi/2])."""
        return self.theta_reduced

    @property
    def assessed(self) -> np.ndarray:
        """True at nodes where a coefficient set is valid."""
        return self.status != OUTSIDE_AERO_DATA

    @property
    def double_node(self) -> np.ndarray:
        """True at nodes that share their angle with a neighbour (a jump)."""
        same = self.theta_reduced[1:] == self.theta_reduced[:-1]
        return np.concatenate([same, [False]]) | np.concatenate([[False], same])


@dataclass
class _Node:
    """A direct solve at one reduced angle (internal to the table builder)."""

    theta: float
    problem: DirectionProblem
    search: OnsetSearch | None
    status: int
    speed: float
    branch: int
    top: float = math.inf  # top of the last window (inf: none or open at the limit)

    @property
    def finite(self) -> bool:
        return self.status == ASSESSED

    @property
    def shape(self) -> tuple[int, bool]:
        """What must agree along a segment: the status, and whether the windows close."""
        return self.status, math.isinf(self.top)


class _Builder:
    """Adaptive refinement of V_cr(theta_r) over one interval of constant deciding set."""

    def __init__(self, solve: Callable[[float, tuple[int, ...]], _Node], tolerance: float,
                 relative_tolerance: float) -> None:
        self._solve = solve
        self._tolerance = tolerance
        self._relative_tolerance = relative_tolerance

    def tolerance(self, speed: float) -> float:
        return max(self._tolerance, self._relative_tolerance * speed)

    def interval(self, low: float, high: float, set_index: tuple[int, ...], max_step: float,
                 required: Sequence[float] = ()) -> list[_Node]:
        """Refined nodes from ``low`` to ``high`` [rad], both included, and at every
        angle of ``required`` inside."""
        count = max(1, math.ceil((high - low) / max_step - 1e-9))
        angles = sorted({*np.linspace(low, high, count + 1).tolist(),
                         *(t for t in required if low < t < high)})
        grid = [self._solve(float(t), set_index) for t in angles]
        nodes = [grid[0]]
        for a, b in zip(grid[:-1], grid[1:]):
            nodes += self._between(a, b, set_index)
            nodes.append(b)
        return nodes

    def _between(self, a: _Node, b: _Node, set_index: tuple[int, ...],
                 find_switch: bool = True) -> list[_Node]:
        """Nodes strictly between a and b until every segment passes.

        A segment passes when its midpoint's V_cr and window top are within tolerance of
        the linear interpolation and, unless a switch has already been placed next to
        it, the critical branch is the same at both ends and the midpoint.
        """
        if a.status == b.status == OUTSIDE_AERO_DATA:
            return []
        if find_switch and a.finite and b.finite and a.branch != b.branch:
            switch = self._locate_switch(a, b, set_index)
            if switch:
                return (self._between(a, switch[0], set_index, False) + switch
                        + self._between(switch[-1], b, set_index, False))
        if b.theta - a.theta <= JUMP_WIDTH:
            return []  # a jump: the two nodes become a double node
        m = self._solve(0.5 * (a.theta + b.theta), set_index)
        if a.shape == b.shape == m.shape:
            if not m.finite:
                return [m]
            close = abs(0.5 * (a.speed + b.speed) - m.speed) <= self.tolerance(m.speed)
            if math.isfinite(m.top):
                close &= abs(0.5 * (a.top + b.top) - m.top) <= self.tolerance(m.top)
            if close and (not find_switch or a.branch == m.branch == b.branch):
                return [m]
        return (self._between(a, m, set_index, find_switch) + [m]
                + self._between(m, b, set_index, find_switch))

    def _locate_switch(self, a: _Node, b: _Node, set_index: tuple[int, ...]
                       ) -> list[_Node] | None:
        """Node(s) where the critical eigen-branch changes from a's to b's.

        At theta the signed distance to the switch is the growth rate, at the onset, of
        the branch that is *not* critical: negative on a's side (b's branch still
        stable), positive on b's side (a's branch stable at b's lower onset), zero where
        both cross together. Brent's method finds its root. A kink of V_cr gives one
        node there; a jump gives two nodes closer than JUMP_WIDTH (a double node).
        None if the branches cannot be told apart (the caller then bisects).
        """
        first, second = a.branch, b.branch

        def signed(node: _Node) -> float:
            if not node.finite:
                raise _NoSwitchError
            growth = node.search.critical.branch_growth
            # A very light or heavily damped cable can have real (overdamped)
            # eigenvalues at some directions: the branch lists then differ in length.
            if node.branch == first and second < len(growth):
                return float(growth[second])
            if node.branch == second and first < len(growth):
                return -float(growth[first])
            raise _NoSwitchError

        from scipy.optimize import brentq  # on use: loading a model needs no scipy

        def along(theta: float) -> float:
            return signed(self._solve(theta, set_index))

        try:
            if not signed(a) < 0.0 < signed(b):
                return None
            root = brentq(along, a.theta, b.theta, xtol=SWITCH_TOLERANCE)
        except (_NoSwitchError, ValueError):
            return None
        left = self._solve(root - 0.25 * JUMP_WIDTH, set_index)
        right = self._solve(root + 0.25 * JUMP_WIDTH, set_index)
        if left.finite and right.finite and left.shape == right.shape and (
                abs(left.speed - right.speed) <= self.tolerance(min(left.speed, right.speed))
                and not abs(left.top - right.top) > self.tolerance(min(left.top, right.top))):
            return [self._solve(root, set_index)]
        return [left, right]


class _NoSwitchError(Exception):
    """The critical branches at a point are neither of the two being separated."""


def _set_breakpoints(sets: Sequence[AeroCoefficients], inclination: float) -> list[float]:
    """Reduced angles in (0, pi/2) where |beta| reaches an edge of some set's validity.

    On the reduced range sin|beta| = sin(theta_r) cos(phi) grows with theta_r, so the
    deciding set is constant between consecutive breakpoints.
    """
    points = set()
    cos_phi = math.cos(inclination)
    for coefficients in sets:
        for edge in coefficients.valid_beta:
            ratio = math.sin(edge) / cos_phi if cos_phi > 0.0 else math.inf
            if 0.0 < ratio < 1.0:
                points.add(math.asin(ratio))
    return sorted(points)


def build_direction_table(
    model: GalerkinModel,
    coefficient_sets: AeroCoefficients | Sequence[AeroCoefficients],
    inclination: float,
    speed_factor: float,
    *,
    diameter: float | None = None,
    kinematic_viscosity: float | None = None,
    max_speed: float = DEFAULT_MAX_SPEED,
    max_step_deg: float = DEFAULT_MAX_STEP_DEG,
    tolerance: float = DEFAULT_TOLERANCE,
    relative_tolerance: float = DEFAULT_RELATIVE_TOLERANCE,
    damping_speed_step: float = 0.25,
    damping_max_speed: float = 60.0,
    progress: Callable[[int, int | None], None] | None = None,
    required_nodes: Sequence[float] = (),
    span: SpanWind | SectorSpans | None = None,
) -> DirectionTable:
    """Build the adaptive V_cr and damping table over theta_r in [0, 90] deg.

    Args:
        model: the Galerkin model.
        coefficient_sets: one set or several in priority order.
        inclination: chord inclination phi [rad].
        speed_factor: k_v = U / V.
        diameter, kinematic_viscosity: b [m] and nu [m^2/s] for Reynolds-number data
            (see :func:`stability_problem_at`).
        max_speed: onset search limit [m/s].
        max_step_deg: largest node spacing [deg] (the initial grid).
        tolerance, relative_tolerance: a segment is accepted when its midpoint's direct
            V_cr is within max(tolerance [m/s], relative_tolerance V_cr) of the linear
            interpolation.
        damping_speed_step, damping_max_speed: damping-row speed grid [m/s].
        progress: optional callable(done, total): called after every direct solve with
            total None while nodes are being added, then for every damping row with the
            final node count.
        required_nodes: wind angles [rad] (any, folded here) that must be nodes, e.g. the
            design direction, so the table holds their direct solve exactly.
        span: the wind along the span (:func:`.directions.stability_problem_at`), or None.
            Its sets change along the span, not at yaw edges of the chord: the reduced
            range is one interval. With a terrain per sector (:class:`.sector_wind.
            SectorSpans`) each node holds the envelope of the terrains of the four
            directions it stands for (:func:`_envelope`), and the folded sector
            boundaries cut the range (a double node where the terrains change).
    """
    sets = as_coefficient_sets(coefficient_sets)
    required = [float(fold_theta(t)) for t in required_nodes]
    solves = 0
    solved: dict[tuple[float, tuple[int, ...]], _Node] = {}

    def solve(theta: float, set_index: tuple[int, ...]) -> _Node:
        nonlocal solves
        if (theta, set_index) in solved:  # Brent re-evaluates the bracket ends
            return solved[theta, set_index]
        if solves >= MAX_SOLVES:
            raise InputError(f"the direction table needs more than {MAX_SOLVES} direct "
                             "solves to meet its tolerance: loosen direction_tolerance")
        if sectored:  # set_index holds the terrains of the interval
            node = _envelope([_solved_node(stability_problem_at(
                model, sets, inclination, speed_factor, theta, diameter=diameter,
                kinematic_viscosity=kinematic_viscosity, span=span.spans[key]), max_speed)
                for key in set_index])
        else:
            node = _solved_node(stability_problem_at(
                model, sets, inclination, speed_factor, theta, diameter=diameter,
                kinematic_viscosity=kinematic_viscosity, yaw_sets=set_index, span=span),
                max_speed)
        solves += 1
        if progress is not None:
            progress(solves, None)
        solved[theta, set_index] = node
        return node

    builder = _Builder(solve, tolerance, relative_tolerance)
    sectored = isinstance(span, SectorSpans)
    if sectored:  # the terrains of a node's four directions change at these angles
        cuts = sorted({float(fold_theta(b)) for b in span.boundaries()} - {0.0, HALF_PI})
    else:
        cuts = [] if span is not None else _set_breakpoints(sets, inclination)
    edges = [0.0, *cuts, HALF_PI]
    nodes: list[_Node] = []
    max_step = math.radians(max_step_deg)
    previous = None
    for low, high in zip(edges[:-1], edges[1:]):
        _, beta = wind_angles(horizontal_wind_local(0.5 * (low + high), inclination))
        if sectored:
            valid = span.image_terrains(0.5 * (low + high))
        else:
            valid = tuple(range(len(sets))) if span is not None else yaw_set_indices(
                sets, float(beta))
        if not valid:
            part = [_outside_node(t, inclination) for t in (low, high)]
        else:
            part = builder.interval(low, high, valid, max_step, required)
        if nodes and (previous == valid if sectored
                      else nodes[-1].problem.yaw_sets == part[0].problem.yaw_sets):
            part = part[1:]  # same sets (terrains) on both sides of this edge: no jump
        nodes += part
        previous = valid
    nodes = _merge_jumps(nodes, inclination, builder.tolerance)
    return _table(nodes, sets, max_speed, damping_speed_step, damping_max_speed,
                  tolerance, relative_tolerance, progress)


def _outside_node(theta: float, inclination: float) -> _Node:
    """A node where no set is used (no solve)."""
    alpha, beta = (float(x) for x in wind_angles(horizontal_wind_local(theta, inclination)))
    problem = DirectionProblem(theta, alpha, beta, (), ())
    return _Node(theta, problem, None, OUTSIDE_AERO_DATA, math.nan, -1)


def _outside(problem: DirectionProblem) -> DirectionProblem:
    return DirectionProblem(problem.theta, problem.alpha, problem.beta, (), ())


def _solved_node(problem: DirectionProblem, max_speed: float) -> _Node:
    search = problem.find_onsets(max_speed)
    if search is None or not search.search_range[0] < search.search_range[1]:
        return _Node(problem.theta, _outside(problem), None, OUTSIDE_AERO_DATA, math.nan, -1)
    if not search.windows:
        return _Node(problem.theta, problem, search, STABLE_TO_LIMIT, math.inf, -1)
    return _Node(problem.theta, problem, search, ASSESSED, search.critical_speed,
                 search.critical.branch, search.window_top)


@dataclass(frozen=True)
class _Envelope:
    """The conservative reading of several problems at one reduced angle (one per
    terrain that the angle's four directions see): the least damping, assessed where all
    are; the sets, segments and onset of the problem with the least V_cr (``chosen``).
    It answers what :func:`_table` asks of a :class:`DirectionProblem`."""

    theta: float
    alpha: float
    beta: float
    problems: tuple[DirectionProblem, ...]
    chosen: int

    @property
    def yaw_sets(self) -> tuple[int, ...]:
        return self.problems[self.chosen].yaw_sets

    @property
    def set_index(self) -> int:
        return self.problems[self.chosen].set_index

    @property
    def held_below(self) -> float:
        return self.problems[self.chosen].held_below

    @property
    def speed_range(self) -> tuple[float, float]:
        """The speeds [m/s] at which every problem is assessed (nan, nan: none)."""
        ranges = [p.speed_range for p in self.problems]
        low, high = max(r[0] for r in ranges), min(r[1] for r in ranges)
        return (low, high) if low <= high else (math.nan, math.nan)

    @property
    def segments(self):
        """The chosen problem's segments within :attr:`speed_range`."""
        low, high = self.speed_range
        return tuple(dataclasses.replace(x, low=max(x.low, low), high=min(x.high, high))
                     for x in self.problems[self.chosen].segments
                     if x.high >= low and x.low <= high)

    def least_damping_ratio(self, speeds: np.ndarray) -> np.ndarray:
        """The least over the problems (nan where any is not assessed)."""
        return np.minimum.reduce([p.least_damping_ratio(speeds) for p in self.problems])


def _envelope(nodes: list[_Node]) -> _Node:
    """One node of the terrains' nodes at one angle, on the safe side of each: not
    assessed if one is not, else the union of their unstable windows (V_cr the least,
    the top the highest), the least damping, the onset of the least V_cr. One node is
    itself (a single terrain gives its own table, bit for bit)."""
    if len(nodes) == 1:
        return nodes[0]
    first = nodes[0]
    if any(n.status == OUTSIDE_AERO_DATA for n in nodes):
        return _Node(first.theta, _outside(first.problem), None, OUTSIDE_AERO_DATA,
                     math.nan, -1)
    chosen = min(range(len(nodes)), key=lambda k: (nodes[k].speed, -nodes[k].top))
    problem = _Envelope(first.theta, first.problem.alpha, first.problem.beta,
                        tuple(n.problem for n in nodes), chosen)
    windows: list[list[float]] = []
    for low, high in sorted(w for n in nodes for w in n.search.windows):
        if windows and low <= windows[-1][1]:
            windows[-1][1] = max(windows[-1][1], high)
        else:
            windows.append([low, high])
    best = nodes[chosen]
    search = OnsetSearch(tuple((a, b) for a, b in windows), best.search.search_range,
                         best.search.critical)
    if not windows:
        return _Node(first.theta, problem, search, STABLE_TO_LIMIT, math.inf, -1)
    return _Node(first.theta, problem, search, ASSESSED, windows[0][0], best.branch,
                 windows[-1][1])


def _merge_jumps(nodes: list[_Node], inclination: float,
                 tolerance: Callable[[float], float]) -> list[_Node]:
    """Nodes closer than JUMP_WIDTH become a double node at their middle angle, or one
    node (the lower V_cr) where their values agree within ``tolerance`` (a steep but
    continuous stretch, not a jump)."""
    merged: list[_Node] = []
    k = 0
    while k < len(nodes):
        run = k
        while run + 1 < len(nodes) and nodes[run + 1].theta - nodes[k].theta <= JUMP_WIDTH:
            run += 1
        left, right = nodes[k], nodes[run]
        if run == k:
            merged.append(left)
        elif (left.status == right.status == ASSESSED and left.shape == right.shape
              and abs(left.speed - right.speed) <= tolerance(min(left.speed, right.speed))
              and not abs(left.top - right.top) > tolerance(min(left.top, right.top))):
            merged.append(left if (left.speed, -left.top) <= (right.speed, -right.top)
                          else right)
        else:
            middle = 0.5 * (left.theta + right.theta)
            alpha, beta = (float(x) for x in
                           wind_angles(horizontal_wind_local(middle, inclination)))
            for node in (left, right):
                node.theta = middle
                node.problem = dataclasses.replace(node.problem, theta=middle, alpha=alpha,
                                                   beta=beta)
                merged.append(node)
        k = run + 1
    return merged


def _table(nodes, sets, max_speed, damping_speed_step, damping_max_speed, tolerance,
           relative_tolerance, progress) -> DirectionTable:
    speeds = np.arange(0.0, damping_max_speed + 0.5 * damping_speed_step, damping_speed_step)
    damping = np.full((len(nodes), len(speeds)), np.nan)
    for k, node in enumerate(nodes):
        if node.status != OUTSIDE_AERO_DATA:
            low, high = node.problem.speed_range
            inside = (speeds >= low) & (speeds <= high)
            if inside.any():
                damping[k, inside] = node.problem.least_damping_ratio(speeds[inside])
        if progress is not None:
            progress(k + 1, len(nodes))
    return DirectionTable(
        theta_reduced=np.array([n.theta for n in nodes]),
        alpha=np.array([n.problem.alpha for n in nodes]),
        beta=np.array([n.problem.beta for n in nodes]),
        status=np.array([n.status for n in nodes], dtype=int),
        critical_speed=np.array([n.speed for n in nodes]),
        deciding_set=np.array([n.problem.set_index for n in nodes], dtype=int),
        speed_range=np.array([n.problem.speed_range for n in nodes], dtype=float),
        critical_branch=np.array([n.branch for n in nodes], dtype=int),
        windows=tuple(() if n.search is None else n.search.windows for n in nodes),
        max_speed=float(max_speed),
        damping_speeds=speeds,
        damping_ratio=damping,
        set_names=tuple(s.name for s in sets),
        tolerance=float(tolerance),
        relative_tolerance=float(relative_tolerance),
        segments=tuple(tuple((float(x.low), float(x.high), int(x.set_index))
                             for x in n.problem.segments) for n in nodes),
        held_below=np.array([n.problem.held_below for n in nodes], dtype=float),
    )


# ---------------------------------------------------------------------------
# Reading the table


def fold_theta(theta):
    """Reduced angle theta_r [rad] in [0, pi/2] of any wind angle ``theta`` [rad]:
    theta mod pi, mirrored about pi/2. Float in, float out; array in, array out."""
    wrapped = wrap_two_pi(theta)
    half = wrapped - math.pi * (wrapped >= math.pi)
    return np.minimum(half, math.pi - half) if isinstance(half, np.ndarray) else min(
        half, math.pi - half)
