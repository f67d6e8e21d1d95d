"""Host side of the parallel-expansion RRT-Connect (`kernels/planners_parallel.py`).

`ParallelPlanner` has OMPL's lifecycle (setup, solve, clear) for one problem with the whole
device; `plan_parallel_batch` plans many problems in one launch per iteration (S slots each).
The kernels run over the robot's specialised checks (`planning.specialized`). On CUDA a chunk
of iterations (expand + publish launches, the path walk and the copy of the statuses to pinned
host memory) is one CUDA graph: a chunk costs one graph launch and one synchronisation. Found
paths are shortcut and densely re-validated on a CPU checker (`kernel_planner.finish_path`),
where that short sequential work is fastest.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from ..collision import Checker
from ..kernels.planners import STATUS_STOPPED
from ..robot import RobotModel
from ..upload import put_samplers, put_scenes
from .kernel_planner import _derived_seeds, _endpoint_failure, check_batch, finish_path
from .samplers import Sampler
from .shortcut import PathShortcutter
from .solve_loop import AttemptCounters, solve_loop
from .specialized import robot_module
from .status import PlanResult, PlanStats, PlanStatus

NAME = "prrtc"


@dataclass(frozen=True)
class ParallelPlannerConfig:
    range: float = 0.5  # maximum extension (joint-space L2): pRRTC's default
    resolution: float = 1.0 / 32.0  # joint-space distance between checked configurations
    samples: int = 512  # new configurations per problem and iteration (pRRTC's default)
    max_nodes: int = 65536  # per tree
    # Most nodes one connection attempt adds along the free part of its line (RRT-Connect's connect
    # loop, cut short: hundreds of slots connect at once, and each chain node grows the scans).
    connect_nodes: int = 8
    dynamic_domain: bool = True
    balance: bool = True  # the smaller tree gets the larger share of the slots
    dd_radius: float = 4.0
    dd_alpha: float = 1e-4
    dd_min_radius: float = 1.0
    retreat: float = 0.25  # as KernelPlannerConfig.retreat
    chunk: int = 4  # iterations of the first launch group; later groups are 4x longer, up to max_chunk
    max_chunk: int = 64
    max_waypoints: int = 1024  # longest raw path the device walk returns (longer: copied from the trees)
    graphs: bool = True  # CUDA: record each chunk as a CUDA graph
    simplify: bool = True
    shortcut_rounds: int = 10
    seed: int = 0

    def __post_init__(self):
        for name in ("range", "resolution"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if int(self.connect_nodes) < 0:
            raise ValueError(f"connect_nodes must be at least 0, got {self.connect_nodes!r}")
        for name in ("samples", "max_nodes", "chunk", "max_chunk", "max_waypoints"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be at least 1, got {getattr(self, name)!r}")


class _Engine:
    """Device arrays and launches of P problems (problem p plans in environment p)."""

    def __init__(self, robot: RobotModel, robot_arrays, env_arrays, sampler_arrays, problems: int,
                 config: ParallelPlannerConfig, device: str):
        from ..device import init_warp
        from ..kernels import planners_parallel as K
        from ..kernels import types

        self.wp = wp = init_warp()
        self.K, self.config, self.device, self.problems = K, config, device, problems
        self.cuda = str(device).startswith("cuda")
        self.kernels = K.kernels_for(robot_module(robot_arrays))
        self.lanes = self.kernels.lanes if self.cuda else 1
        self.slots, dof, n, P = config.samples, robot.dof, config.max_nodes, problems
        self.params = p = types.PlannerParams()
        p.range, p.resolution, p.max_nodes = config.range, config.resolution, n
        p.dynamic_domain, p.balance = int(config.dynamic_domain), int(config.balance)
        p.dd_radius, p.dd_alpha, p.dd_min_radius = config.dd_radius, config.dd_alpha, config.dd_min_radius
        p.retreat = config.retreat
        zeros = lambda shape, dtype=float: wp.zeros(shape, dtype=dtype, device=device)  # noqa: E731
        rows = 2 * P * n
        self.nodes, self.parent, self.radius = zeros((rows, dof)), zeros(rows, wp.int32), zeros(rows)
        self.count, self.published = zeros((P, 2), wp.int32), zeros((P, 2), wp.int32)
        self.rng = zeros(P * self.slots, wp.uint32)
        self.status, self.full = zeros(P, wp.int32), zeros(P, wp.int32)
        self.connection, self.stats = zeros((P, 2), wp.int32), zeros((P, K.NUM_STATS), wp.int32)
        self.path_buf, self.length = zeros((P, config.max_waypoints, dof)), zeros(P, wp.int32)
        self.env_index = wp.array(np.arange(P, dtype=np.int32), dtype=wp.int32, device=device)
        self.ends, self.seeds = zeros((P, 2, dof)), zeros(P, wp.int32)
        # Host mirrors (pinned on CUDA, so that the recorded graphs copy into them): the inputs of a
        # reset, and the small results every chunk returns (one problem: its path buffer too).
        host = lambda a: wp.zeros(a.shape, dtype=a.dtype, device="cpu", pinned=self.cuda)  # noqa: E731
        self._inputs = [(self.ends, host(self.ends)), (self.seeds, host(self.seeds))]
        outputs = [self.status, self.stats, self.published, self.length] + ([self.path_buf] if P == 1 else [])
        self._outputs = [(a, host(a)) for a in outputs]
        self.host = {id(a): h.numpy() for a, h in self._inputs + self._outputs}
        self.robot_arrays, self.env_arrays, self.sampler_arrays = robot_arrays, env_arrays, sampler_arrays
        wp.load_module(self.kernels.module, device=device)
        self.chunks = [config.chunk]
        while self.chunks[-1] < config.max_chunk:
            self.chunks.append(min(self.chunks[-1] * 4, config.max_chunk))
        self._graphs: dict[object, object] = {}
        if self.cuda and config.graphs:  # recorded once: a chunk then costs one launch and one sync
            try:
                for key, record in [("reset", self._reset)] + [(k, lambda k=k: self._chunk(k)) for k in self.chunks]:
                    with wp.ScopedCapture(device=device, force_module_load=False) as capture:
                        record()
                    self._graphs[key] = capture.graph
            except Exception as exc:  # a driver or Warp version that cannot record these: plain launches
                warnings.warn(f"parallel planner: CUDA graphs unavailable ({exc}); launching each kernel",
                              RuntimeWarning, stacklevel=2)
                self._graphs = {}

    # ------------------------------------------------------------------ launches
    def _launch(self, kernel, dim: int, inputs: list) -> None:
        self.wp.launch(kernel, dim=dim, inputs=inputs, device=self.device)

    def _finish(self) -> None:
        """The path walk and the small results to their host mirrors."""
        self._launch(self.kernels.path, self.problems, [self.params, self.status, self.connection, self.nodes,
                                                         self.parent, self.path_buf, self.length])
        for array, mirror in self._outputs:
            self.wp.copy(mirror, array)

    def _reset(self) -> None:
        for array, mirror in self._inputs:
            self.wp.copy(array, mirror)
        self._launch(self.kernels.reset, self.problems * self.lanes,
                     [self.robot_arrays, self.env_arrays, self.params, self.env_index, self.ends, self.seeds,
                      self.slots, self.lanes, self.nodes, self.parent, self.radius, self.count, self.published,
                      self.rng, self.status, self.full, self.connection, self.stats])
        self._finish()

    def _chunk(self, iterations: int) -> None:
        """`iterations` iterations, then `_finish`."""
        k, P = self.kernels, self.problems
        for _ in range(iterations):
            self._launch(k.expand, P * self.slots * self.lanes,
                         [self.robot_arrays, self.env_arrays, self.sampler_arrays, self.params, self.env_index,
                          self.published, self.slots, self.lanes, self.config.connect_nodes, self.nodes,
                          self.parent, self.radius, self.count, self.rng, self.status, self.full, self.stats,
                          self.connection])
            self._launch(k.publish, P, [self.params, self.full, self.count, self.status, self.stats, self.published])
        self._finish()

    def _run_recorded(self, key, record: Callable[[], None]) -> None:
        graph = self._graphs.get(key)
        if graph is not None:
            self.wp.capture_launch(graph)
        else:
            record()
        self.wp.synchronize_device(self.device)

    def mirror(self, array) -> np.ndarray:
        """The host copy of a device array, as of the last reset or chunk."""
        return self.host[id(array)]

    def reset(self, starts: np.ndarray, goals: np.ndarray, seeds: np.ndarray, active: np.ndarray | None = None):
        """Fresh trees rooted at each problem's start and goal; returns the statuses (solved where the
        straight edge is free, STATUS_INVALID_ENDPOINTS where an end collides). Problems not `active`
        are stopped."""
        self.mirror(self.ends)[...] = np.stack([starts, goals], axis=1)
        self.mirror(self.seeds)[...] = seeds
        self._run_recorded("reset", self._reset)
        status = self.mirror(self.status).copy()
        if active is not None and not active.all():
            status[~active] = STATUS_STOPPED
            self.status.assign(status)
        return status

    def run(self, stop: Callable[[], bool], status: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Chunks until no problem runs or stop(); `status` comes from `reset`. Returns the final
        statuses and, per problem, the seconds into this call at which its solving chunk returned
        (0 for problems solved by the reset, nan for unsolved)."""
        K = self.K
        found = np.where(status == K.STATUS_SOLVED, 0.0, np.nan)
        t0, i = time.perf_counter(), 0
        while (status == K.STATUS_RUNNING).any() and not stop():
            k = self.chunks[min(i, len(self.chunks) - 1)]
            i += 1
            self._run_recorded(k, lambda: self._chunk(k))
            status = self.mirror(self.status).copy()
            newly = np.isnan(found) & (status == K.STATUS_SOLVED)
            found[newly] = time.perf_counter() - t0
        return status, found

    def start_attempt(self, starts: np.ndarray, goals: np.ndarray, seeds: np.ndarray,
                      active: np.ndarray) -> np.ndarray:
        """`reset`, keeping the statuses for `search`; per problem, whether both ends are valid."""
        self._status = self.reset(starts, goals, seeds[:self.problems], np.asarray(active, bool))
        return self._status != self.K.STATUS_INVALID_ENDPOINTS

    def search(self, stop: Callable[[], bool], active: np.ndarray,
               between_chunks: Callable[[], int | None] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """`run` after `start_attempt`: per problem, solved, and when (seconds into this call)."""
        assert between_chunks is None, "the parallel planner swaps no sampler during a search"
        self._status, found = self.run(stop, self._status)
        return self._status == self.K.STATUS_SOLVED, found

    def raw_path(self, p: int) -> np.ndarray:
        return self.path(p)

    def path(self, p: int) -> np.ndarray:
        """Problem p's raw path (start .. goal) after it was solved."""
        p = int(p)
        n = int(self.mirror(self.length)[p])
        if n > 0:
            if self.problems == 1:
                return self.mirror(self.path_buf)[0, :n].astype(np.float64)
            return self.path_buf[p:p + 1].numpy()[0, :n].astype(np.float64)
        # Longer than the device walk holds: copy the problem's trees and walk them here.
        N = self.config.max_nodes
        base = 2 * p * N
        nodes = self.nodes[base:base + 2 * N].numpy()
        parent = self.parent[base:base + 2 * N].numpy()
        halves = []
        for row in self.connection[p:p + 1].numpy()[0]:
            chain = []
            while row >= 0:
                chain.append(row - base)
                row = int(parent[row - base])
            halves.append(chain)
        return nodes[halves[0][::-1] + halves[1]].astype(np.float64)

    def problem_stats(self, p: int) -> AttemptCounters:
        K, s = self.K, self.mirror(self.stats)[int(p)]
        return AttemptCounters(int(s[K.STAT_ITERATIONS]), int(s[K.STAT_MIXTURE]), int(s[K.STAT_UNIFORM]),
                               int(s[K.STAT_CHECKS]), self.mirror(self.published)[int(p)].tolist())


def _cpu_checker(checker: Checker) -> Checker:
    """The checker that finishes paths: `checker` itself on the CPU, else a CPU twin of its scene."""
    if checker.device == "cpu":
        return checker
    return Checker(checker.robot, checker.scene, checker.backend, "cpu", replace(checker.config))


class ParallelPlanner:
    """Parallel-expansion RRT-Connect for one robot in one scene (OMPL lifecycle: setup, solve, clear).

    `checker` gives the scene and the planning device; paths are finished on `finish_checker`
    (default: a CPU checker of the same scene).
    """

    def __init__(self, checker: Checker, sampler: Sampler | None = None,
                 config: ParallelPlannerConfig | None = None, finish_checker: Checker | None = None):
        self.checker, self.robot, self.device = checker, checker.robot, checker.device
        self.config = config or ParallelPlannerConfig()
        self.sampler = sampler or Sampler.uniform(self.robot.dof)
        self._finish_checker = finish_checker
        self._engine: _Engine | None = None
        self._shortcutter: PathShortcutter | None = None
        self._attempt = 0

    @property
    def name(self) -> str:
        return f"{NAME}:{self.sampler.name}"

    @property
    def finish_checker(self) -> Checker:
        if self._finish_checker is None:
            self._finish_checker = _cpu_checker(self.checker)
        return self._finish_checker

    def setup(self) -> "ParallelPlanner":
        """Allocate the trees, build the kernels and record the launches (not planning time)."""
        if self._engine is None:
            if self.config.simplify:
                self._shortcutter = PathShortcutter(self.finish_checker, self.config.shortcut_rounds)
            samplers = put_samplers([self.sampler], self.robot.dof, self.device)
            self._engine = _Engine(self.robot, self.checker.robot_arrays, self.checker.env_arrays, samplers, 1,
                                   self.config, self.device)
        return self

    def clear(self) -> None:
        """Forget previous queries: the next solve starts with fresh trees and seeds."""
        self._attempt = 0

    def solve(self, start, goal, time_limit: float = 10.0, terminate: Callable[[], bool] | None = None,
              problem=None) -> PlanResult:
        """Plan start -> goal until solved, `time_limit` seconds pass, or `terminate()` is true."""
        engine = self.setup()._engine
        t0 = time.perf_counter()
        deadline = t0 + time_limit
        stop = lambda: time.perf_counter() >= deadline or bool(terminate and terminate())  # noqa: E731
        stats = PlanStats(restarts=0, range=self.config.range, search_s=0.0)

        def result(status, path=(), reason=()):
            return PlanResult(problem=problem, status=status, time_s=time.perf_counter() - t0,
                              joint_names=self.robot.joint_names, path=np.asarray(path, np.float64),
                              planner=self.name, seed=self.config.seed, reason=list(reason), stats=stats)

        bad, reasons, start, goal = _endpoint_failure(self.robot, None, start, goal)  # limits
        if bad is None and self.checker.static_collisions:
            bad, reasons, _, _ = _endpoint_failure(self.robot, self.finish_checker, start, goal)
        if bad is not None:
            return result(bad, reason=reasons)
        first = self._attempt + 1
        seeds = lambda a: _derived_seeds([self.config.seed, first + a], 2)  # noqa: E731 (the last: shortcut's)
        finish = lambda p, raw, s: finish_path(self.finish_checker, raw, start, goal, self._shortcutter,  # noqa: E731
                                               int(s[-1]))
        outcome = solve_loop(engine, [start], [goal], [True], stop, seeds, finish, [stats])
        self._attempt += outcome.attempts
        stats.search_s = outcome.search_s
        if outcome.invalid[0]:
            bad, reasons, _, _ = _endpoint_failure(self.robot, self.finish_checker, start, goal)
            if bad is None:  # the specialised check and the reference disagree on an end
                bad, reasons = PlanStatus.INVALID_START, ["the specialised check rejects the start or goal"]
            return result(bad, reason=reasons)
        if outcome.paths[0] is not None:
            return result(PlanStatus.EXACT_SOLUTION, outcome.paths[0])
        return result(PlanStatus.TIMEOUT, reason=[f"no solution within {time_limit:g} s"])


@dataclass
class BatchTimings:
    search_s: float  # the kernel loop (resets and chunks)
    finish_s: float  # shortcutting and dense re-validation on the CPU
    total_s: float  # the call, set-up included
    setup_s: float  # uploads, kernel loading, graph recording


def plan_parallel_batch(robot: RobotModel, checkers: list[Checker], starts, goals,
                        samplers: list[Sampler] | None = None, config: ParallelPlannerConfig | None = None,
                        time_limit: float = 10.0, device: str | None = None) -> tuple[list[PlanResult], BatchTimings]:
    """Plan P problems together: one launch per iteration over every problem's slots.

    `checkers[p]` gives problem p's scene and finishes its path (a CPU checker is fastest at
    that); the search runs on `device` (default: the first checker's). Unsolved problems (full
    trees, a path failing the dense check) start over within the time limit. Result p's time_s
    is the search time until the chunk that solved it returned.
    """
    from ..device import resolve_device
    from ..upload import put_robot

    config = config or ParallelPlannerConfig()
    t0 = time.perf_counter()
    check_batch("plan_parallel_batch", checkers, starts, goals, samplers)
    first = checkers[0]
    device = resolve_device(device) if device else first.device
    P = len(checkers)
    samplers = samplers or [Sampler.uniform(robot.dof)] * P
    fields = [c.occupancy.distance_field() for c in checkers] if first.backend == "voxels" else None
    env_arrays = put_scenes([c.scene for c in checkers], device, first.backend, grid=first.grid, fields=fields,
                            voxel_margin=first.config.voxel_margin, simd=False)
    robot_arrays = first.robot_arrays if first.device == device else put_robot(robot, device)
    engine = _Engine(robot, robot_arrays, env_arrays, put_samplers(samplers, robot.dof, device), P, config, device)
    label = f"{NAME}:batch"
    results: list[PlanResult | None] = [None] * P
    s_all, g_all = np.zeros((P, robot.dof)), np.zeros((P, robot.dof))
    for i, c in enumerate(checkers):
        bad, reasons, s, g = _endpoint_failure(robot, c, starts[i], goals[i])
        if bad is not None:
            results[i] = PlanResult(problem=i, status=bad, time_s=0.0, joint_names=robot.joint_names, path=[],
                                    planner=label, seed=config.seed, reason=reasons)
        else:
            s_all[i], g_all[i] = s, g
    shortcutters: dict[int, PathShortcutter] = {}

    def finish(i, raw, _seeds):
        shortcutter = None
        if config.simplify:  # one per checker: batches repeat scenes
            if id(checkers[i]) not in shortcutters:
                shortcutters[id(checkers[i])] = PathShortcutter(checkers[i], config.shortcut_rounds)
            shortcutter = shortcutters[id(checkers[i])]
        return finish_path(checkers[i], raw, s_all[i], g_all[i], shortcutter,
                           int(_derived_seeds([config.seed, i, 1])[0]))

    setup_s = time.perf_counter() - t0
    deadline = time.perf_counter() + time_limit
    pending = [r is None for r in results]
    outcome = solve_loop(engine, s_all, g_all, np.array(pending), lambda: time.perf_counter() >= deadline,
                         lambda a: _derived_seeds([config.seed, a], P), finish)
    for i in np.flatnonzero(pending):
        path = outcome.paths[i]
        if outcome.invalid[i]:  # the specialised check rejects an end the reference accepted
            results[i] = PlanResult(problem=i, status=PlanStatus.INVALID_START, time_s=0.0,
                                    joint_names=robot.joint_names, path=[], planner=label, seed=config.seed,
                                    reason=["the specialised check rejects the start or goal"])
            continue
        results[i] = PlanResult(problem=i, status=PlanStatus.EXACT_SOLUTION if path is not None else PlanStatus.TIMEOUT,
                                time_s=float(outcome.found_s[i]) if path is not None else outcome.search_s,
                                joint_names=robot.joint_names, path=path if path is not None else [],
                                planner=label, seed=config.seed,
                                reason=[] if path is not None else [f"no solution within {time_limit:g} s"],
                                stats=outcome.stats[i])
    search_s, finish_s = outcome.search_s, outcome.finish_s
    return results, BatchTimings(search_s=search_s, finish_s=finish_s, total_s=time.perf_counter() - t0,
                                 setup_s=setup_s)
