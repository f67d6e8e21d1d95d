"""OMPL geometric planners over firewarp's batched collision checker.

An :class:`OMPLPlanner` owns one ``ob.SpaceInformation`` over ``RealVectorStateSpace(D)`` bounded by
the robot's joint limits, a Python ``StateValidityChecker`` calling ``Checker.valid_states`` and a
``MotionValidator`` calling ``Checker.valid_edges``, so OMPL never interpolates or checks states on
its own. Any planner class in ``ompl.geometric`` can be used by name (``"ompl:RRTConnect"``).

Lifecycle (OMPL's): construct -> :meth:`OMPLPlanner.setup` (done lazily) -> :meth:`solve` (any
number of queries; the planner's data structures are cleared between them) -> :meth:`close`.

Notes on the OMPL 2.0.1 nanobind bindings (measured):

* callbacks must return a Python ``bool``, never ``numpy.bool_``;
* ``pdef.getStartState(i)`` can segfault: start/goal are never read back from OMPL (we keep our own
  arrays); should that be needed, use ``planner.getPlannerInputStates().nextStart()``;
* the 3-argument ``checkMotion(s1, s2, lastValid)`` cannot be overridden from Python: the binding
  falls back to the 2-argument check and leaves ``lastValid`` untouched (fraction 0), so KPIECE-family
  planners discard partially valid motions instead of keeping their valid prefix (correct, slower);
* the SpaceInformation keeps the Python validity checker/motion validator alive from C++, out of
  the garbage collector's sight: they must not reference the OMPLPlanner (or anything holding the
  SpaceInformation), or the whole object graph leaks (nanobind reports it at exit);
* states are allocated with ``si.allocState()`` (``space.allocState()`` leaks); the returned object
  owns its state, so it must NOT also be passed to ``si.freeState`` (double free, measured);
  ``state[i]`` is unchecked, so only indices ``< D`` are ever used;
* ``planner.params()`` is not usable from Python; planner parameters are set through their
  ``setXxx`` methods (see ``params=`` of :class:`OMPLPlanner`).

Seeding: OMPL draws every RNG's seed from one process-wide generator, and
``ompl.util.RNG.setSeed`` only has effect before the first RNG exists. :func:`seed_ompl` therefore
applies the *first* seed requested in a process (before any OMPL object is built); a different seed
requested later is **not re-applied** (a warning is issued and ``stats["seed_applied"]`` is False).
Runs are reproducible for the same seed *and* the same sequence of queries in a fresh process.
"""

from __future__ import annotations

import math
import time
import warnings
from typing import Any

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from .status import PlanResult, PlanStats, PlanStatus, path_length

PREFIX = "ompl:"
DEFAULT_PLANNER = "ompl:RRTConnect"
DEFAULT_EDGE_STEP = 0.01  # m of sphere motion between checked edge configurations (= validation's)
# Range used by the CLI when none is given: OMPL's own default, 0.2 x the space's extent (~2.7 rad for
# the Fetch), solved 2 of bookshelf_small 1-10 in 10 s with RRTConnect; 0.5 solved 7 (measured).
RECOMMENDED_RANGE = 0.5

# OMPL's INFO output ("RRTConnect: Created 5 states ...") swamps progress bars; keep warnings.
ou.setLogLevel(ou.LOG_WARN)


class UnknownPlannerError(ValueError):
    """A planner name that does not resolve; the message lists the available names."""


# ---------------------------------------------------------------------------------------- names
def available_planners() -> list[str]:
    """All OMPL geometric planners in the installed bindings, as ``"ompl:<Class>"``."""
    names = []
    for name in dir(og):
        obj = getattr(og, name)
        if not name.startswith("_") and isinstance(obj, type) and issubclass(obj, ob.Planner):
            names.append(PREFIX + name)
    return sorted(names)


def resolve_planner(name: str) -> type:
    """``"ompl:RRTConnect"`` (or plain ``"RRTConnect"``, any case) -> the ``og`` planner class."""
    text = str(name).strip()
    bare = text[len(PREFIX):] if text.lower().startswith(PREFIX) else text
    if ":" in bare:
        raise UnknownPlannerError(
            f"unknown planner {name!r}: only the 'ompl:' family exists; choices: "
            f"{', '.join(available_planners())}")
    classes = {n[len(PREFIX):]: getattr(og, n[len(PREFIX):]) for n in available_planners()}
    if bare in classes:
        return classes[bare]
    folded = {k.lower(): v for k, v in classes.items()}
    if bare.lower() in folded:
        return folded[bare.lower()]
    raise UnknownPlannerError(f"unknown planner {name!r}; choices: {', '.join(available_planners())}")


def canonical_name(name: str) -> str:
    """``"rrtconnect"`` -> ``"ompl:RRTConnect"``."""
    return PREFIX + resolve_planner(name).__name__


# ---------------------------------------------------------------------------------------- seeds
class _SeedState:
    seed: int | None = None      # the seed OMPL's generator follows (set by us), if any
    rng_started: bool = False    # whether we have built OMPL objects (RNGs) in this process
    warned: set = set()


def seed_ompl(seed: int | None) -> bool:
    """Seed OMPL's process-wide RNG. Returns True if OMPL's sampling now follows ``seed``.

    Only the first seed of a process is applied, and only if no OMPL object was built before it;
    later (different) seeds are not re-applied and trigger a warning. ``None`` leaves OMPL alone.
    """
    if seed is None:
        return False
    seed = int(seed)
    if seed <= 0:
        raise ValueError(f"OMPL seeds must be positive integers, got {seed}")
    if _SeedState.seed == seed:
        return True
    if _SeedState.seed is None and not _SeedState.rng_started:
        ou.RNG.setSeed(seed)
        if int(ou.RNG.getSeed()) == seed:
            _SeedState.seed = seed
            return True
    key = (_SeedState.seed, seed)
    if key not in _SeedState.warned:
        _SeedState.warned.add(key)
        first = (f"the first seed, {_SeedState.seed}," if _SeedState.seed is not None
                 else "OMPL's unseeded generator")
        warnings.warn(f"OMPL's RNG can be seeded only once per process, before first use; seed {seed} "
                      f"is not re-applied ({first} stays in effect)", RuntimeWarning, stacklevel=3)
    return False


# ---------------------------------------------------------------------------------------- callbacks
def _state_to_array(state, dim: int) -> np.ndarray:
    return np.fromiter((state[i] for i in range(dim)), dtype=np.float64, count=dim)


class _Counters:
    __slots__ = ("states", "motions")

    def __init__(self) -> None:
        self.states = 0
        self.motions = 0


class _StateValidity(ob.StateValidityChecker):
    # Holds the checker's single-query interface, never the OMPLPlanner: the SpaceInformation keeps
    # this object alive from C++, where Python's GC cannot see it, so a reference back to the planner
    # would leak the lot.
    def __init__(self, si, dim: int, checker, counters: _Counters):
        super().__init__(si)
        self._dim, self._one, self._counters = dim, checker.one_at_a_time(), counters

    def isValid(self, state) -> bool:
        self._counters.states += 1
        return self._one.state([state[i] for i in range(self._dim)])


class _MotionValidity(ob.MotionValidator):
    """Straight joint-space edge check, one recorded launch per motion.

    With ``edge_step`` (metres) the edge is checked at enough configurations that no robot sphere
    moves more than ``edge_step`` between them (the lever-arm bound also used by
    :func:`firewarp.planning.validate.validate_path`); with ``resolution`` (joint-space distance) at
    ``ceil(|b - a| / resolution)`` steps, the checker's fixed-resolution semantics.
    """

    def __init__(self, si, dim: int, checker, counters: _Counters, *, lever: np.ndarray | None,
                 edge_step: float | None, resolution: float | None):
        super().__init__(si)
        self._dim, self._one, self._counters = dim, checker.one_at_a_time(), counters
        self._lever = None if lever is None else [float(x) for x in lever]
        self._edge_step = edge_step
        self._resolution = resolution or checker.config.edge_resolution

    def checkMotion(self, s1, s2) -> bool:
        self._counters.motions += 1
        a = [s1[i] for i in range(self._dim)]
        b = [s2[i] for i in range(self._dim)]
        if self._edge_step is not None:
            motion = sum(abs(y - x) * w for x, y, w in zip(a, b, self._lever))
            steps = math.ceil(motion / self._edge_step)
        else:
            steps = math.ceil(math.sqrt(sum((y - x) * (y - x) for x, y in zip(a, b))) / self._resolution)
        return self._one.edge(a, b, steps)


# ---------------------------------------------------------------------------------------- planner
class OMPLPlanner:
    """One OMPL geometric planner bound to a robot and a collision checker (one scene).

    Parameters
    ----------
    robot : firewarp.robot.RobotModel (joint names, limits, ``prepare_state``, ``lever_arms``).
    checker : firewarp.collision.Checker for the scene (``valid_states``/``valid_edges``/``explain``).
    planner : ``"ompl:<Class>"``; see :func:`available_planners`.
    range : the planner's maximum motion length (``setRange``), None for OMPL's default. Ignored
        with a warning for planners without ``setRange``.
    simplify : shortcut/smooth the solution with ``og.PathSimplifier`` (collision-checked).
    simplify_time : seconds allowed for simplification, within what is left of the query's time
        limit (at least one pass is always made, so ``time_s`` can exceed the limit slightly).
    seed : see :func:`seed_ompl` (applied once per process).
    edge_step : metres of sphere motion between the configurations checked along an edge (lever-arm
        bound, the same criterion as :func:`~firewarp.planning.validate.validate_path`); default 1 cm.
        The checker's own default (1/32 joint-space distance) lets spheres move up to ~7 cm
        between checks, and its paths fail the 1 cm dense validation (2 of 7 measured).
    edge_resolution : use the checker's fixed joint-space resolution instead (``valid_edges(...,
        resolution=edge_resolution)``; ``"default"`` = the checker's own default, 1/32).
    params : extra planner settings by setter name, e.g. ``{"GoalBias": 0.1}`` -> ``setGoalBias(0.1)``.

    Each :meth:`solve` builds a fresh OMPL planner object over the shared ``SpaceInformation``
    (construct -> configure -> ``setProblemDefinition`` -> ``setup`` -> ``solve`` -> ``clear``),
    so no state leaks from one query to the next.
    """

    def __init__(self, robot, checker, planner: str = DEFAULT_PLANNER, *, range: float | None = None,
                 simplify: bool = True, simplify_time: float = 1.0, seed: int | None = None,
                 edge_step: float | None = DEFAULT_EDGE_STEP, edge_resolution: float | str | None = None,
                 params: dict[str, Any] | None = None):
        self._cls = resolve_planner(planner)
        self.name = PREFIX + self._cls.__name__
        self.robot, self.checker = robot, checker
        self.joint_names = tuple(robot.joint_names)
        self.dim = len(self.joint_names)
        self.range = None if range is None else float(range)
        if self.range is not None and not self.range > 0:
            raise ValueError(f"range must be positive, got {range}")
        self.simplify = bool(simplify)
        self.simplify_time = float(simplify_time)
        self.seed = None if seed is None else int(seed)
        if edge_resolution is not None:
            edge_step = None
            edge_resolution = None if edge_resolution == "default" else float(edge_resolution)
            if edge_resolution is not None and not (math.isfinite(edge_resolution) and edge_resolution > 0):
                raise ValueError(f"edge_resolution must be a positive joint-space distance, got {edge_resolution}")
            self._edge_mode = "checker-default" if edge_resolution is None else f"joint {edge_resolution:g}"
        elif edge_step is not None:
            edge_step = float(edge_step)
            if not edge_step > 0:
                raise ValueError(f"edge_step must be positive, got {edge_step}")
            self._edge_mode = f"sphere {edge_step:g} m"
        else:
            self._edge_mode = "checker-default"
        self.edge_step, self.edge_resolution = edge_step, edge_resolution
        self.params = dict(params or {})
        self._seed_applied = seed_ompl(self.seed)
        self._counters = _Counters()
        self._si = self._space = self._simplifier = self._planner = None
        self._range_warned = False

    # --------------------------------------------------------------- lifecycle
    def setup(self) -> "OMPLPlanner":
        """Build the state space and SpaceInformation (idempotent)."""
        if self._si is not None:
            return self
        _SeedState.rng_started = True
        space = ob.RealVectorStateSpace(self.dim)
        bounds = ob.RealVectorBounds(self.dim)
        lower = np.asarray(self.robot.lower, np.float64)
        upper = np.asarray(self.robot.upper, np.float64)
        for i in range(self.dim):
            bounds.setLow(i, float(lower[i]))
            bounds.setHigh(i, float(upper[i]))
            space.setDimensionName(i, self.joint_names[i])
        space.setBounds(bounds)
        si = ob.SpaceInformation(space)
        lever = None
        if self.edge_step is not None:
            from .validate import DEFAULT_LEVER_MARGIN
            lever = np.asarray(self.robot.lever_arms(), np.float64) * DEFAULT_LEVER_MARGIN
        si.setStateValidityChecker(_StateValidity(si, self.dim, self.checker, self._counters))
        si.setMotionValidator(_MotionValidity(si, self.dim, self.checker, self._counters, lever=lever,
                                              edge_step=self.edge_step, resolution=self.edge_resolution))
        si.setup()
        self._space, self._si = space, si
        self._simplifier = og.PathSimplifier(si) if self.simplify else None
        self._make_planner()  # fail early on bad settings
        return self

    @property
    def space_information(self):
        """The OMPL SpaceInformation (after `setup`), for planners built outside this class."""
        return self.setup()._si

    def _make_planner(self):
        planner = self._cls(self._si)
        if self.range is not None:
            if hasattr(planner, "setRange"):
                planner.setRange(self.range)
            elif not self._range_warned:
                self._range_warned = True
                warnings.warn(f"{self.name} has no range setting; range {self.range:g} is ignored",
                              RuntimeWarning, stacklevel=3)
        for key, value in self.params.items():
            setter_name = "set" + key[:1].upper() + key[1:]
            setter = getattr(planner, setter_name, None)
            if setter is None:
                raise ValueError(f"{self.name} has no setting {key!r} (no {setter_name})")
            setter(value)
        return planner

    def clear(self) -> None:
        """Forget the previous query's data structures (OMPL ``Planner::clear``)."""
        if self._planner is not None:
            self._planner.clear()
            self._planner = None

    def close(self) -> None:
        """Release the OMPL objects (the planner can be set up again afterwards)."""
        self.clear()
        self._simplifier = self._si = self._space = None

    def __enter__(self) -> "OMPLPlanner":
        return self.setup()

    def __exit__(self, *exc) -> None:
        self.close()

    # --------------------------------------------------------------- queries
    def check_endpoints(self, start, goal) -> tuple[PlanStatus | None, list[str], np.ndarray, np.ndarray]:
        """Clamp start/goal to the limits and collision-check both in one batch.

        Returns (INVALID_START | INVALID_GOAL | None, reasons, start, goal).
        """
        start = np.asarray(start, np.float64).reshape(-1)
        goal = np.asarray(goal, np.float64).reshape(-1)
        prepared = []
        for which, q, status in (("start", start, PlanStatus.INVALID_START),
                                 ("goal", goal, PlanStatus.INVALID_GOAL)):
            if q.shape != (self.dim,) or not np.all(np.isfinite(q)):
                return status, [f"{which} state must be {self.dim} finite values, got {q.tolist()}"], start, goal
            try:
                prepared.append(np.asarray(self.robot.prepare_state(q), np.float64))
            except ValueError as exc:  # JointLimitError
                return status, [f"limit: {exc}"], start, goal
        start, goal = prepared
        ok = np.asarray(self.checker.valid_states(np.stack([start, goal]))).reshape(-1)
        if not ok[0]:
            return PlanStatus.INVALID_START, self._explain(start), start, goal
        if not ok[1]:
            return PlanStatus.INVALID_GOAL, self._explain(goal), start, goal
        return None, [], start, goal

    def _explain(self, q: np.ndarray) -> list[str]:
        try:
            reasons = list(self.checker.explain(q))
        except Exception as exc:  # explanation is best effort; the verdict stands
            reasons = [f"explain failed: {type(exc).__name__}: {exc}"]
        return reasons or ["invalid (checker gave no reason)"]

    def solve(self, start, goal, time_limit: float = 10.0, problem: Any = None) -> PlanResult:
        """Plan from ``start`` to ``goal`` (joint vectors) within ``time_limit`` seconds.

        Start and goal are clamped with ``robot.prepare_state`` and checked first; an invalid one
        gives ``INVALID_START``/``INVALID_GOAL`` with the checker's explanation, without planning.
        """
        t0 = time.perf_counter()
        stats = PlanStats(time_limit_s=float(time_limit), seed_applied=self._seed_applied, rng_seed=_SeedState.seed,
                          edge_check=self._edge_mode)
        self._counters.states = self._counters.motions = 0

        def result(status: PlanStatus, path=(), reason=()) -> PlanResult:
            stats.state_checks = self._counters.states
            stats.motion_checks = self._counters.motions
            return PlanResult(problem=problem, status=status, time_s=time.perf_counter() - t0,
                              joint_names=self.joint_names, path=np.asarray(path, np.float64),
                              planner=self.name, seed=self.seed, reason=list(reason), stats=stats)

        bad, reasons, start, goal = self.check_endpoints(start, goal)
        if bad is not None:
            return result(bad, reason=reasons)

        self.setup()
        self.clear()
        si = self._si
        planner = self._planner = self._make_planner()
        pdef = ob.ProblemDefinition(si)
        # si.allocState() objects own their memory: never si.freeState() them (double free).
        s_state, g_state = si.allocState(), si.allocState()
        for i in range(self.dim):
            s_state[i] = float(start[i])
            g_state[i] = float(goal[i])
        pdef.setStartAndGoalStates(s_state, g_state)
        planner.setProblemDefinition(pdef)
        planner.setup()
        # OMPL picks its default range during setup(); report what was used.
        stats.range = float(planner.getRange()) if hasattr(planner, "getRange") else None
        try:
            t_plan = time.perf_counter()
            ompl_status = planner.solve(max(float(time_limit), 1e-3))
            stats.plan_time_s = time.perf_counter() - t_plan
            stats.ompl_status = ompl_status.asString()
            status = PlanStatus.from_ompl(ompl_status)
            if status not in (PlanStatus.EXACT_SOLUTION, PlanStatus.APPROXIMATE_SOLUTION):
                reason = ([f"no solution within {float(time_limit):g} s"] if status is PlanStatus.TIMEOUT
                          else [stats.ompl_status])
                return result(status, reason=reason)
            path = pdef.getSolutionPath()
            stats.raw_waypoints = int(path.getStateCount())
            if self._simplifier is not None and status is PlanStatus.EXACT_SOLUTION:
                t_simp = time.perf_counter()
                # Within the query's time limit (one pass is always made), at most simplify_time.
                budget = min(self.simplify_time, float(time_limit) - (t_simp - t0))
                self._simplifier.simplify(path, max(budget, 0.0), True)
                stats.simplify_time_s = time.perf_counter() - t_simp
            waypoints = np.array([_state_to_array(path.getState(i), self.dim)
                                  for i in range(path.getStateCount())]).reshape(-1, self.dim)
            del path
        finally:
            self.clear()
            del pdef

        if status is PlanStatus.EXACT_SOLUTION:
            # OMPL copies the query states into the path; snap float noise so the endpoints are
            # bit-exact (anything further off is left for validation to report, never patched over
            # with an unchecked segment).
            if len(waypoints) == 1:
                waypoints = np.vstack([waypoints, waypoints])
            if np.max(np.abs(waypoints[0] - start)) <= 1e-9:
                waypoints[0] = start
            if np.max(np.abs(waypoints[-1] - goal)) <= 1e-9:
                waypoints[-1] = goal
            reason: list[str] = []
        else:
            reason = [f"approximate solution only (goal not reached within {float(time_limit):g} s)"]
        stats.waypoints = int(len(waypoints))
        stats.path_length = path_length(waypoints)
        return result(status, path=waypoints, reason=reason)


# ---------------------------------------------------------------------------------------- helpers
def make_planner(name: str, robot, checker, **kwargs) -> OMPLPlanner:
    """Planner factory by family prefix (``ompl:`` for now)."""
    return OMPLPlanner(robot, checker, name, **kwargs)


def plan_problem(problem, robot, checker, planner: str = DEFAULT_PLANNER, time_limit: float = 10.0,
                 **kwargs) -> PlanResult:
    """Solve one ``firewarp.datasets.mbm.Problem`` (``id``, ``start``, ``goal``) with a fresh planner."""
    p = OMPLPlanner(robot, checker, planner, **kwargs)
    try:
        return p.solve(problem.start, problem.goal, time_limit=time_limit, problem=problem.id)
    finally:
        p.close()
