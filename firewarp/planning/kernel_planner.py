"""Host side of the Warp kernel planners (RRT-Connect, BiEST): set-up, chunked solve, paths.

The planning loop runs inside one kernel launch per chunk of iterations; between chunks the host
checks the termination condition, so time limits hold to within one chunk (a few ms at most).
A found path is shortcut in one kernel launch (`planning.shortcut`) that ends by checking every edge
of the result densely (no sphere moves more than 1 cm between checked configurations) before it is
reported; a path that fails the dense check is discarded and the search restarts within the
remaining time. On CUDA, RRT-Connect runs a warp of threads per tree pair (`kernels/planners_lanes`).
"""

from __future__ import annotations

import enum
import math
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..collision import LATTICE_DIRECTIONS, Checker
from ..device import RecordedLaunch
from ..robot import JointLimitError, RobotModel
from ..upload import check_width, put_robot, put_samplers, put_scenes
from .samplers import CONNECT_COMPONENTS, ENCLOSURE_REACH, Experience, Sampler
from .shortcut import PathShortcutter
from .solve_loop import AttemptCounters, solve_loop
from .status import PlanResult, PlanStats, PlanStatus
from .validate import validate_path


class Algorithm(enum.Enum):
    RRT_CONNECT = "rrtc"
    BIEST = "biest"


KD_STACK = 96  # kd-tree search depth before falling back to a linear scan
FIRST_CHUNK = 256  # iterations of the first launch (at most ~1 ms even where an iteration costs µs)
MAX_CHUNK_GROWTH = 4.0  # per launch
SAMPLER_CAPACITY = 16384  # GMM centres a planner's sampler arrays hold (FIRE: ~100-3,000; STATIC: every one, 9,214)

# OMPL's SelfConfig: default range = 0.2 x the space's maximum extent (diagonal of the joint box).
SELF_CONFIG_RANGE_FRACTION = 0.2


@dataclass(frozen=True)
class KernelPlannerConfig:
    algorithm: Algorithm = Algorithm.RRT_CONNECT
    range: float | None = None  # None: OMPL's default, 0.2 x maximum extent
    resolution: float = 1.0 / 32.0  # joint-space distance between checked configurations
    max_nodes: int = 32768  # per tree
    instances: int = 1  # independent tree pairs per problem; the first to succeed wins
    dynamic_domain: bool = False  # VAMP's default for RRT-Connect; off in the paper's settings
    balance: bool = False  # grow the smaller tree (VAMP); OMPL's RRTConnect alternates
    dd_radius: float = 4.0
    dd_alpha: float = 1e-4
    dd_min_radius: float = 1.0
    # Dynamic domain only: a node whose domain radius has shrunk below the range or to dd_min_radius
    # (thousands of blocked extensions, e.g. a goal deep in a thin shelf) retries a blocked extension
    # at this fraction of the step. Without it such a goal tree can stall for the whole time limit.
    retreat: float = 0.25
    # BiEST: density neighbourhood and connection radius = 0.5 x range. OMPL's BiEST counts density
    # within range / 3 and tries every node of the other tree within the whole range; one radius
    # for both is kept so that the README's BiEST results stay what this code computes.
    neighbor_fraction: float = 0.5
    chunk_seconds: float = 0.002  # target duration of one launch
    # RRT-Connect with a warp of threads per tree pair (kernels/planners_lanes.py); None: on CUDA.
    # On the CPU it runs with one lane (no SIMD scan, no kd-tree): for tests, not speed.
    cooperative: bool | None = None
    simplify: bool = True
    shortcut_rounds: int = 10
    seed: int = 0
    # RRT-Connect: how a mixture sampler's critical samples are used (`samplers.Experience`: the paper's
    # GMM, or firewarp's CONNECT over the `experience_components` samples nearest the goal).
    experience: Experience = Experience.GMM
    experience_components: int = CONNECT_COMPONENTS
    # A link whose enclosure at the goal each reset counts (`KernelPlanner.goal_blocked_directions`: the lattice
    # directions meeting a primitive within goal_probe_reach m, as `Checker.blocked_directions`); None: off.
    goal_probe_link: str | None = None
    goal_probe_reach: float = ENCLOSURE_REACH

    def __post_init__(self):
        if self.experience is Experience.CONNECT and self.algorithm is not Algorithm.RRT_CONNECT:
            raise ValueError(f"experience {self.experience.value!r} is RRT-Connect's (rrtc), not "
                             f"{self.algorithm.value}'s")
        if self.experience_components < 1:
            raise ValueError(f"experience_components must be at least 1, got {self.experience_components}")

    @classmethod
    def from_dict(cls, data: dict) -> "KernelPlannerConfig":
        data = dict(data)
        if "algorithm" in data:
            data["algorithm"] = Algorithm(data["algorithm"])
        if "experience" in data:
            data["experience"] = Experience(data["experience"])
        return cls(**data)


def default_range(robot: RobotModel) -> float:
    return SELF_CONFIG_RANGE_FRACTION * float(np.linalg.norm(robot.upper - robot.lower))


class _Engine:
    """Kernel arrays for B = P x instances planner instances over P environments (problems)."""

    def __init__(self, planners, robot: RobotModel, config: KernelPlannerConfig, range_: float,
                 robot_arrays, env_arrays, sampler_arrays, problems: int, device: str):
        import warp as wp

        from ..kernels import planners_lanes, types

        self.wp, self.planners, self.config, self.device = wp, planners, config, device
        self.robot_arrays, self.env_arrays, self._sampler_arrays = robot_arrays, env_arrays, sampler_arrays
        self.problems, dof = problems, robot.dof
        self.batch = b = problems * config.instances
        self.planners_lanes, cuda = planners_lanes, str(device).startswith("cuda")
        if config.cooperative and config.algorithm is not Algorithm.RRT_CONNECT:
            raise ValueError("the cooperative kernel runs RRT-Connect only")
        self.cooperative = config.algorithm is Algorithm.RRT_CONNECT and (
            cuda if config.cooperative is None else config.cooperative)
        self.lanes = lanes = planners_lanes.LANES if self.cooperative and cuda else 1
        rows = 2 * b * config.max_nodes
        self.params = p = types.PlannerParams()
        p.range, p.resolution, p.max_nodes = range_, config.resolution, config.max_nodes
        p.dynamic_domain, p.balance = int(config.dynamic_domain), int(config.balance)
        p.dd_radius, p.dd_alpha, p.dd_min_radius = config.dd_radius, config.dd_alpha, config.dd_min_radius
        p.neighbor_range = config.neighbor_fraction * range_
        p.retreat = config.retreat
        p.experience = types.EXPERIENCE_CONNECT if config.experience is Experience.CONNECT else types.EXPERIENCE_GMM
        p.experience_components = config.experience_components
        p.probe = int(config.goal_probe_link is not None)
        p.probe_link = robot.link_names.index(config.goal_probe_link) if p.probe else 0
        p.probe_reach = config.goal_probe_reach
        zeros = lambda shape, dtype=float: wp.zeros(shape, dtype=dtype, device=device)  # noqa: E731
        self.trees = t = types.TreeArrays()
        t.nodes, t.parent = zeros((rows, dof)), zeros(rows, wp.int32)
        t.node_value = zeros(rows + 8)  # SIMD scans read up to 7 values past a tree's last node
        # Column copy for the CPU's SIMD nearest-neighbour scan (read 8 nodes past the last one).
        from ..kernels.collide import SIMD_MAX_DOF

        p.simd_scan = int(str(device) == "cpu" and bool(env_arrays.native) and dof <= SIMD_MAX_DOF
                          and not self.cooperative)
        columns = -(-config.max_nodes // 8) * 8 if p.simd_scan else 1
        t.node_columns = zeros((2 * b * dof, columns))
        t.count, t.weight_sum = zeros((b, 2), wp.int32), zeros((b, 2))
        t.work = zeros((3 * b * lanes, dof))  # per lane: sample, candidate, edge interpolation
        # The kd-tree serves only the thread kernels without the SIMD scan (the cooperative kernel scans
        # with its lanes): otherwise its arrays are stubs (at 100 x 128 CUDA tree pairs they are ~2.5 GB).
        p.kd_tree = int(not p.simd_scan and not self.cooperative)
        kd_rows, kd_batch = (rows, b) if p.kd_tree else (1, 1)
        t.kd_left, t.kd_right = zeros(kd_rows, wp.int32), zeros(kd_rows, wp.int32)
        t.kd_dim = zeros(kd_rows, wp.int32)
        t.kd_stack, t.kd_bound = zeros((kd_batch, KD_STACK), wp.int32), zeros((kd_batch, KD_STACK))
        t.kd_offset = zeros((kd_batch, KD_STACK, robot.dof))
        t.nearest_d2 = zeros(b)
        t.component, t.component_count = zeros(self._component_shape(sampler_arrays), wp.int32), zeros(b, wp.int32)
        connect = config.experience is Experience.CONNECT
        t.component_key = zeros((b, config.experience_components) if connect else (1, 1))  # the selection's heap
        t.link_pose = zeros((b * lanes, len(robot.link_names)), wp.transform)
        t.sphere_world = zeros((b * lanes, robot.num_spheres + len(robot.link_names)), wp.vec3)
        self.rng, self.status = zeros(b * lanes, wp.uint32), zeros(b, wp.int32)
        self.connection = zeros((b, 2), wp.int32)
        self.stats, self.checks = zeros((b, planners.NUM_STATS), wp.int32), zeros(b, wp.int32)
        self.blocked = zeros(b, wp.int32)  # the reset's goal probe
        self._probe_directions = wp.array(LATTICE_DIRECTIONS.astype(np.float32), dtype=wp.vec3, device=device)
        self.env_index = wp.array(np.repeat(np.arange(problems), config.instances).astype(np.int32),
                                  dtype=wp.int32, device=device)
        self.chunk = FIRST_CHUNK
        self.resets = 0  # `start_attempt` calls so far
        self._cpu = str(device) == "cpu"
        self._single = self._cpu and b == 1  # one tree pair on the CPU: `search` and friends on scalars
        self._views: dict[int, np.ndarray] = {}  # CPU: host views of the arrays above, by id
        self._host_copies: dict[int, np.ndarray] = {}  # CUDA: host copies as of the last reset or search
        self._winner = np.full(problems, -1)  # per problem, its solving instance in the last search
        self._sampler_views = None  # `_sampler_host`'s (arrays, views) once made
        if self._cpu:  # create the views now (~10 us each): set-up, not planning time
            for array in (self.status, t.nodes, t.parent, t.count, self.connection, self.stats, self.checks,
                          self.blocked, t.component_count, sampler_arrays.centers, sampler_arrays.center_columns,
                          sampler_arrays.center_start):
                self._numpy(array)
        wp.load_module(planners_lanes if self.cooperative else planners, device=device)
        if self.cooperative:
            wp.load_module(planners, device=device)  # its reset kernel
        # Recorded launches (packing the tables' arguments costs ~0.1 ms a launch): set-up, not planning.
        self._reset_launch = self._record_reset()
        self._run_launch = self._record_run()

    def _component_shape(self, sampler_arrays) -> tuple[int, int]:
        """Experience.CONNECT: a row per instance as long as the centre table for one problem (samplers
        written in place fill it up), as its largest environment's for a batch; else a stub."""
        if self.config.experience is not Experience.CONNECT:
            return 1, 1
        if self.problems == 1:
            return self.batch, sampler_arrays.centers.shape[0]
        return self.batch, max(1, int(np.diff(sampler_arrays.center_start.numpy()).max()))

    @property
    def sampler_arrays(self):
        return self._sampler_arrays

    @sampler_arrays.setter
    def sampler_arrays(self, arrays) -> None:
        old = self._sampler_arrays
        for array in (old.centers, old.center_columns, old.center_start):  # their cached views keep them alive
            self._views.pop(id(array), None)
        self._sampler_arrays = arrays
        if self._component_shape(arrays)[1] > self.trees.component.shape[1]:  # a longer table (CUDA uploads)
            self.trees.component = self.wp.zeros(self._component_shape(arrays), dtype=self.wp.int32,
                                                 device=self.device)
            self._reset_launch = self._record_reset()
        self.trees.component_count.fill_(-1)  # Experience.CONNECT: select among the new centres
        self._run_launch = self._record_run()  # the recorded launch holds the old ones

    def write_sampler(self, sampler: Sampler) -> bool:
        """CPU, one problem: write `sampler` into the current arrays in place, where its centres fit
        and its sigma^2, lambda and wide share are theirs (or it is uniform: no centres). The recorded launch
        stays valid, so a swap costs microseconds instead of an upload and a re-recorded launch
        (~0.5 ms). False where it cannot: the caller uploads new arrays."""
        if not self._cpu or self.problems != 1:
            return False
        k = 0 if sampler.is_uniform else len(sampler.centers)
        centers, columns, start, mixture = self._sampler_host()
        if k > len(centers) or (k and mixture != _mixture_key(sampler.mix, math.sqrt(sampler.sigma2), sampler.wide)):
            return False
        centers[:k] = sampler.centers
        if columns is not None:
            columns[:, :k] = centers[:k].T
        start[0], start[1] = 0, k
        self._numpy(self.trees.component_count)[:] = -1  # Experience.CONNECT: select among the new centres
        return True

    def _sampler_host(self):
        """CPU: (host views of the centres, their columns or None, center_start; the mixture's float32 key),
        made once per sampler arrays (reading a Warp struct's fields and numpy scalars cost more than the copy)."""
        arrays = self._sampler_arrays
        kept = self._sampler_views
        if kept is None or kept[0] is not arrays:
            kept = self._sampler_views = (arrays, (self._numpy(arrays.centers),
                                                   self._numpy(arrays.center_columns) if arrays.simd else None,
                                                   self._numpy(arrays.center_start),
                                                   _mixture_key(arrays.mix, arrays.sigma, arrays.wide)))
        return kept[1]

    def _recorded(self, kernel, io: dict, inputs: list, outputs: list, lanes: int = 1) -> RecordedLaunch:
        dim = self.batch * lanes
        launch = self.wp.launch(kernel, dim=dim, inputs=inputs, outputs=outputs, device=self.device,
                                record_cmd=True, **({"block_dim": lanes} if lanes > 1 else {}))
        return RecordedLaunch(launch, io, dim, self.device, dim)

    def _record_reset(self) -> RecordedLaunch:
        P, wp, b, dof = self.planners, self.wp, self.batch, self.robot_arrays.dof
        root = P.NO_DOMAIN if self.config.algorithm is Algorithm.RRT_CONNECT else 0.0
        io = {name: wp.zeros(shape, dtype=dtype, device=self.device)
              for name, shape, dtype in (("start", (b, dof), float), ("goal", (b, dof), float), ("seed", b, wp.int32))}
        return self._recorded(P.reset_trees_kernel, io,
                              [self.robot_arrays, self.env_arrays, self.params, self._probe_directions, self.env_index,
                               io["start"], io["goal"], io["seed"], root, self.lanes],
                              [self.trees, self.rng, self.status, self.stats, self.checks, self.blocked])

    def _record_run(self) -> RecordedLaunch:
        P = self.planners
        io = {"iterations": self.wp.zeros(1, dtype=self.wp.int32, device=self.device)}
        models = [self.robot_arrays, self.env_arrays, self.sampler_arrays, self.params, self.env_index,
                  io["iterations"]]
        state = [self.trees, self.rng, self.status, self.connection, self.stats, self.checks]
        if self.cooperative:
            return self._recorded(self.planners_lanes.rrt_connect_lanes_kernel, io, models + [self.lanes] + state,
                                  [], self.lanes)
        kernel = P.rrt_connect_kernel if self.config.algorithm is Algorithm.RRT_CONNECT else P.biest_kernel
        return self._recorded(kernel, io, models + state, [])

    def start_attempt(self, starts: np.ndarray, goals: np.ndarray, seeds: np.ndarray,
                      active: np.ndarray) -> np.ndarray:
        """Fresh trees rooted at the problems' starts and goals; per problem, whether both are valid."""
        n, run = self.config.instances, self._reset_launch
        self.resets += 1
        if self._single:  # one tree pair on the CPU: straight into the launch's views (numpy's calls cost more)
            views = run.views
            views["start"][0], views["goal"][0], views["seed"][0] = starts[0], goals[0], seeds[0]
            run.launch()
            return [int(self._numpy(self.status)[0]) != self.planners.STATUS_INVALID_ENDPOINTS]
        run.put("start", np.repeat(starts, n, axis=0).astype(np.float32))
        run.put("goal", np.repeat(goals, n, axis=0).astype(np.float32))
        run.put("seed", np.asarray(seeds[:self.batch], np.int32))
        run.launch()
        self._host_copies = {}
        status = self._numpy(self.status).reshape(self.problems, n)
        return (status != self.planners.STATUS_INVALID_ENDPOINTS).all(axis=1)

    def search(self, stop: Callable[[], bool], active: np.ndarray,
               between_chunks: Callable[[], int | None] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Launch chunks until every active problem has a solved instance, trees fill, or stop().

        `between_chunks()` runs before each launch (it may swap the sampler: the trees are kept); an
        int it returns caps that launch's iterations (the adapted chunk size is kept for the next).
        Returns, per problem, solved, and the seconds into this call at which the chunk that solved
        it returned.
        """
        if self._single:
            return self._search_single(stop, active, between_chunks)
        cfg, P, active = self.config, self.planners, np.asarray(active, bool)
        t_run = time.perf_counter()
        self._winner = winner = np.full(self.problems, -1)
        found_s = np.full(self.problems, np.nan)
        status = self._numpy(self.status).copy()
        stopped = np.repeat(~active, cfg.instances)
        status[stopped] = P.STATUS_STOPPED
        self._assign(self.status, status)
        while not stop():
            cap = between_chunks() if between_chunks is not None else None
            run_chunk = self._run_launch  # re-read: between_chunks may have installed another sampler
            t_launch = time.perf_counter()
            iterations = self.chunk if cap is None else max(1, min(self.chunk, int(cap)))
            run_chunk.put("iterations", np.array([iterations], np.int32))
            run_chunk.launch()
            status = self._numpy(self.status)  # (synchronises)
            status = int(status[0]) if self.batch == 1 else status.copy()
            elapsed = time.perf_counter() - t_launch
            self._adapt_chunk(iterations, elapsed)
            if self.batch == 1:  # one tree pair: the bookkeeping below on a scalar (numpy's calls cost more)
                if status == P.STATUS_SOLVED and winner[0] < 0 and active[0]:
                    winner[0], found_s[0] = 0, time.perf_counter() - t_run
                if status != P.STATUS_RUNNING:
                    break
                continue
            per_problem = status.reshape(self.problems, cfg.instances)
            newly = (winner < 0) & active & (per_problem == P.STATUS_SOLVED).any(axis=1)
            if newly.any():
                winner[newly] = np.argmax(per_problem[newly] == P.STATUS_SOLVED, axis=1)
                found_s[newly] = time.perf_counter() - t_run
                per_problem[newly] = np.where(per_problem[newly] == P.STATUS_RUNNING, P.STATUS_STOPPED,
                                              per_problem[newly])
                self._assign(self.status, per_problem.reshape(-1))
            if not (per_problem == P.STATUS_RUNNING).any():
                break
        self._host_copies = {}
        return winner >= 0, found_s

    def _adapt_chunk(self, iterations: int, elapsed: float) -> None:
        """After a full chunk, size the next so that one launch takes about chunk_seconds, growing at most 4x a
        launch: a chunk sized on small trees must not grow them so far (BiEST's neighbour counts scan the whole
        tree) that it overruns the time limit. A chunk cut short (by a pending sampler's due) changes nothing."""
        if iterations == self.chunk:
            growth = min(MAX_CHUNK_GROWTH, self.config.chunk_seconds / max(elapsed, 1e-6))
            self.chunk = int(min(max(iterations * growth, 4), 1 << 16))

    def _search_single(self, stop: Callable[[], bool], active: np.ndarray,
                       between_chunks: Callable[[], int | None] | None) -> tuple[np.ndarray, np.ndarray]:
        """`search` for one tree pair on the CPU: the same chunks, bookkeeping on Python scalars."""
        P = self.planners
        t_run = time.perf_counter()
        status_view = self._numpy(self.status)
        if not active[0]:
            status_view[0] = P.STATUS_STOPPED
        solved, found_s = False, math.nan
        while not stop():
            cap = between_chunks() if between_chunks is not None else None
            run_chunk = self._run_launch  # re-read: between_chunks may have installed another sampler
            t_launch = time.perf_counter()
            iterations = self.chunk if cap is None else max(1, min(self.chunk, int(cap)))
            run_chunk.views["iterations"][0] = iterations
            run_chunk.launch()
            status = int(status_view[0])
            elapsed = time.perf_counter() - t_launch
            self._adapt_chunk(iterations, elapsed)
            if status == P.STATUS_SOLVED and active[0]:
                solved, found_s = True, time.perf_counter() - t_run
            if status != P.STATUS_RUNNING:
                break
        self._winner = [0 if solved else -1]
        return [solved], [found_s]

    def raw_path(self, problem: int) -> np.ndarray:
        """The path through the trees of the problem's solving instance (start .. goal)."""
        b, n = problem * self.config.instances + int(self._winner[problem]), self.config.max_nodes
        # Copy only this instance's two trees: on CUDA the whole batch's trees are gigabytes.
        base = int(2 * b * n)
        if self._cpu:  # (views of the whole arrays: rows are absolute)
            nodes, parent, base = self._numpy(self.trees.nodes), self._numpy(self.trees.parent), 0
        else:
            nodes = self.trees.nodes[base:base + 2 * n].numpy()
            parent = self.trees.parent[base:base + 2 * n].numpy()
        ends = self._numpy(self.connection)[b].tolist()
        assert 2 * b * n <= ends[0] < (2 * b + 1) * n, "connection row outside the instance's start tree"
        halves = []
        for row in ends:
            chain = []
            while row >= 0:
                chain.append(row - base)
                row = parent.item(row - base)  # (a Python int: no numpy scalar per node)
            halves.append(chain)
        return nodes.take(halves[0][::-1] + halves[1], axis=0).astype(np.float64)  # (take: ~2/3 of indexing's time)

    def _rows(self, problem: int) -> slice:
        """The rows (tree-pair instances) of problem `problem` in the per-instance arrays."""
        return slice(problem * self.config.instances, (problem + 1) * self.config.instances)

    def iterations(self, problem: int) -> int:
        """Problem `problem`'s iterations as of the last reset or search (its instances summed)."""
        if self._single:  # (polled between chunks: a scalar, not numpy's slice and sum)
            return int(self._numpy(self.stats)[0, self.planners.STAT_ITERATIONS])
        return int(self._host(self.stats)[self._rows(problem), self.planners.STAT_ITERATIONS].sum())

    def goal_blocked_directions(self, problem: int) -> int:
        """The last reset's goal probe for the problem (`KernelPlannerConfig.goal_probe_link`)."""
        return int(self._host(self.blocked)[problem * self.config.instances])

    def problem_stats(self, problem: int) -> AttemptCounters:
        if self._single:  # (Python ints in one conversion per array)
            P, s = self.planners, self._numpy(self.stats)[0].tolist()
            return AttemptCounters(s[P.STAT_ITERATIONS], s[P.STAT_MIXTURE], s[P.STAT_UNIFORM],
                                   self._numpy(self.checks).item(0), self._numpy(self.trees.count)[0].tolist())
        rows = self._rows(problem)
        s, P = self._host(self.stats)[rows].sum(0), self.planners
        return AttemptCounters(int(s[P.STAT_ITERATIONS]), int(s[P.STAT_MIXTURE]), int(s[P.STAT_UNIFORM]),
                               int(self._host(self.checks)[rows].sum()),
                               self._host(self.trees.count)[rows].sum(0).tolist())

    def _host(self, array):
        """Host values of `array` as of the last reset or search (on CUDA one copy per array, not per problem)."""
        if self._cpu:
            return self._numpy(array)
        copy = self._host_copies.get(id(array))
        if copy is None:
            copy = self._host_copies[id(array)] = array.numpy()
        return copy

    def _numpy(self, array):
        """Host values of `array`: on the CPU a cached zero-copy view (creating one costs ~10 us), else a copy."""
        if not self._cpu:
            return array.numpy()
        view = self._views.get(id(array))
        if view is None:
            view = self._views[id(array)] = array.numpy()
        return view

    def _assign(self, array, values: np.ndarray) -> None:
        if self._cpu:
            self._numpy(array)[...] = values
        else:
            array.assign(values)


def _mixture_key(mix: float, sigma: float, wide: float) -> tuple[float, float, float]:
    """(lambda, sigma, the wide share) as the kernels' float32 hold them: a GMM written in place must match them."""
    return float(np.float32(mix)), float(np.float32(sigma)), float(np.float32(wide))


def _endpoint_failure(robot: RobotModel, checker: Checker | None, start, goal):
    """(status, reasons, start, goal): clamp both to the limits and (with a checker) check them in one batch."""
    prepared = []
    for q, status in ((start, PlanStatus.INVALID_START), (goal, PlanStatus.INVALID_GOAL)):
        try:
            prepared.append(robot.prepare_state(q))
        except (JointLimitError, ValueError) as exc:
            return status, [f"limit: {exc}"], None, None
    start, goal = prepared
    if checker is None:
        return None, [], start, goal
    ok = checker.valid_states(np.array(prepared))
    if not ok[0]:
        return PlanStatus.INVALID_START, checker.explain(start), None, None
    if not ok[1]:
        return PlanStatus.INVALID_GOAL, checker.explain(goal), None, None
    return None, [], start, goal


_MASK64, _GOLDEN64 = (1 << 64) - 1, 0x9E3779B97F4A7C15


def _splitmix64(z: int) -> int:
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK64
    return z ^ (z >> 31)


def _derived_seeds(keys: list[int], n: int = 1) -> list[int]:
    """n seeds in [1, 2^31 - 1) from `keys`: SplitMix64 over the keys, then over the index.

    One derivation per attempt, inside the timed solve: numpy's SeedSequence costs ~25 us, this ~5 us.
    """
    h = 0
    for key in keys:
        h = _splitmix64((h + _GOLDEN64 + (int(key) & _MASK64)) & _MASK64)
    return [_splitmix64((h + (i + 1) * _GOLDEN64) & _MASK64) % (2**31 - 2) + 1 for i in range(n)]


def finish_path(checker: Checker, path: np.ndarray, start, goal, shortcutter: PathShortcutter | None, seed: int):
    """Shortcut (unless `shortcutter` is None) and densely re-validate a raw tree path; None if it
    fails the dense check.

    A verifying shortcutter has already checked every edge at the dense spacing inside its launch and
    says which edge failed; `validate_path` runs only without one (naming the colliding links would
    cost ~1.5-3 ms a failure, and the planner searches again anyway).
    """
    path[0], path[-1] = start, goal
    if shortcutter is not None:
        path = shortcutter(path, seed)
        if shortcutter.verified:
            return path, None
        if shortcutter.failure is not None:
            row, tree_edge = shortcutter.failure
            return None, (f"edge {row + 1} of {len(path) - 1} of the shortcut path collides at the dense spacing "
                          f"({'an edge of the tree path' if tree_edge else 'a shortcut'})")
    check = validate_path(path, start, goal, checker, checker.robot)
    return (path, None) if check.valid else (None, check.describe())


class KernelPlanner:
    """A Warp kernel planner for one robot in one scene (OMPL lifecycle: setup, solve, clear)."""

    def __init__(self, checker: Checker, sampler: Sampler | None = None,
                 config: KernelPlannerConfig | None = None):
        from ..kernels import planners

        self.checker, self.robot = checker, checker.robot
        self.device = checker.device
        self._planners = planners
        self.config = config or KernelPlannerConfig()
        self.sampler = sampler or Sampler.uniform(self.robot.dof)
        self._engine: _Engine | None = None
        self._shortcutter: PathShortcutter | None = None
        self._attempt = 0
        self._before_pending: Sampler | None = None  # the sampler a concurrent retrieval replaced

    @property
    def name(self) -> str:
        return f"{self.config.algorithm.value}:{self.sampler.name}"

    @property
    def range(self) -> float:
        return self.config.range if self.config.range is not None else default_range(self.robot)

    def setup(self) -> "KernelPlanner":
        if self._engine is None:
            if self.config.simplify:
                self._shortcutter = PathShortcutter(self.checker, self.config.shortcut_rounds)
            self._engine = _Engine(self._planners, self.robot, self.config, self.range, self.checker.robot_arrays,
                                   self.checker.env_arrays, self._sampler_arrays(), 1, self.device)
        return self

    def set_sampler(self, sampler: Sampler) -> None:
        """Swap the sampler (e.g. FIRE's per-problem GMM) without re-allocating the trees; also
        between chunks of a solve (the trees are kept)."""
        check_width(sampler, self.robot.dof)
        self._before_pending = None  # a sampler chosen here is the one the next query uses
        unchanged = sampler.is_uniform and self.sampler.is_uniform
        self.sampler = sampler
        if self._engine is not None and not unchanged and not self._engine.write_sampler(sampler):
            self._engine.sampler_arrays = self._sampler_arrays()

    def _sampler_arrays(self):
        # CPU: room for GMMs of up to SAMPLER_CAPACITY centres, written in place later (Engine.write_sampler).
        # The centres' column copy serves the SIMD scans: BiEST's near centres, Experience.CONNECT's selection.
        capacity = SAMPLER_CAPACITY if self.device == "cpu" else 0
        simd = bool(self.checker.env_arrays.native) and (self.config.algorithm is Algorithm.BIEST
                                                         or self.config.experience is Experience.CONNECT)
        return put_samplers([self.sampler], self.robot.dof, self.device, simd=simd, capacity=capacity)

    def clear(self) -> None:
        """Forget previous queries: the next solve starts with fresh trees and seeds."""
        self._attempt = 0

    def iterations(self) -> int:
        """The current (or last) attempt's iterations so far: a `terminate` callback may read it between chunks."""
        return self._engine.iterations(0) if self._engine is not None else 0

    def goal_blocked_directions(self) -> int | None:
        """How enclosed `config.goal_probe_link` is at the current (or last) solve's goal: the directions its
        reset counted (`Checker.blocked_directions`' rule, exact rays against the scene's primitives); None
        without a probe or before the first reset. A pending sampler's `pending_due` may read it."""
        if self.config.goal_probe_link is None or self._engine is None or not self._engine.resets:
            return None
        return self._engine.goal_blocked_directions(0)

    def solve(self, start, goal, time_limit: float = 10.0, terminate: Callable[[], bool] | None = None,
              problem=None, pending_sampler: Callable[[], Sampler | None] | None = None,
              pending_due: Callable[[int], int] | None = None) -> PlanResult:
        """Plan start -> goal until solved, `time_limit` seconds pass, or `terminate()` is true.

        `pending_sampler()`, if given, is polled between chunks until it returns a sampler, which is
        then installed for the rest of the query with the trees kept (a retrieval running
        concurrently: `fire.retrieval.ConcurrentRetrieval`); exceptions it raises end the solve.
        The next solve starts again with the sampler the planner had before (unless `set_sampler`
        chose another in between): a query does not inherit the previous query's retrieval.
        `pending_due(iterations)`, if given, says how many more iterations to run before that poll
        (0: poll now), given the query's iterations so far; chunks are cut to land on it
        (`fire.retrieval.DeferredRetrieval`).
        """
        if self._before_pending is not None:  # (before the clock starts)
            self.set_sampler(self._before_pending)
        own = self.sampler
        engine = self.setup()._engine  # allocation and kernel loading are not planning time
        t0 = time.perf_counter()
        deadline = t0 + time_limit
        stop = lambda: time.perf_counter() >= deadline or bool(terminate and terminate())  # noqa: E731
        stats = PlanStats(restarts=0, range=self.range, search_s=0.0)

        polled = [0.0]  # seconds in the pending sampler's polls (a deferred retrieval's own, reported apart)

        def install_pending() -> int | None:
            """Poll the pending retrieval (when due); its sampler is installed once (restarts keep it).
            -> the most iterations the next chunk may run, or None."""
            if pending_sampler is None or stats.sampler_installed_s is not None:
                return None
            iterations = (stats.iterations or 0) + engine.iterations(0)
            if pending_due is not None:
                due = int(pending_due(iterations))
                if due > 0:
                    return due
            t_poll = time.perf_counter()
            sampler = pending_sampler()
            if sampler is not None:
                self.set_sampler(sampler)
                self._before_pending = own  # restored by the next solve
                stats.sampler_installed_s = time.perf_counter() - t0
                stats.iterations_before_sampler = iterations
            polled[0] += time.perf_counter() - t_poll
            return None

        def result(status, path=(), reason=()):
            return PlanResult(problem=problem, status=status, time_s=time.perf_counter() - t0,
                              joint_names=self.robot.joint_names, path=np.asarray(path, np.float64),
                              planner=self.name, seed=self.config.seed, reason=list(reason), stats=stats)

        bad, reasons, start, goal = _endpoint_failure(self.robot, None, start, goal)  # limits
        if bad is not None:
            return result(bad, reason=reasons)
        first = self._attempt + 1
        seeds = lambda a: _derived_seeds([self.config.seed, first + a], engine.batch + 1)  # noqa: E731 (last: shortcut's)
        finish = lambda p, raw, s: finish_path(self.checker, raw, start, goal, self._shortcutter,  # noqa: E731
                                               int(s[-1]))
        outcome = solve_loop(engine, [start], [goal], [True], stop, seeds, finish, [stats], install_pending)
        self._attempt += outcome.attempts
        stats.search_s = outcome.search_s - polled[0]
        if outcome.invalid[0]:  # collisions: which endpoint, and why
            bad, reasons, _, _ = _endpoint_failure(self.robot, self.checker, start, goal)
            assert bad is not None, "the reset kernel and the checker disagree on the endpoints"
            return result(bad, reason=reasons)
        if outcome.paths[0] is not None:
            return result(PlanStatus.EXACT_SOLUTION, outcome.paths[0])
        return result(PlanStatus.TIMEOUT, reason=[f"no solution within {time_limit:g} s"])


def check_batch(name: str, checkers, starts, goals, samplers) -> None:
    """A batch needs at least one problem and one start, goal (and sampler, if given) per checker."""
    if not checkers:
        raise ValueError(f"{name} needs at least one problem (checker)")
    sizes = {"starts": len(starts), "goals": len(goals), **({"samplers": len(samplers)} if samplers else {})}
    if any(n != len(checkers) for n in sizes.values()):
        raise ValueError(f"{name}: {len(checkers)} checkers but "
                         + ", ".join(f"{n} {what}" for what, n in sizes.items()))


def plan_batch(robot: RobotModel, checkers: list[Checker], starts, goals, samplers: list[Sampler] | None = None,
               config: KernelPlannerConfig | None = None, time_limit: float = 10.0,
               device: str | None = None) -> tuple[list[PlanResult], dict]:
    """Plan P problems in one launch per chunk (each with `config.instances` tree pairs).

    The form that fills a GPU. `checkers[p]` supplies problem p's scene (its own device is used for
    the final dense validation); the planning arrays live on `device` (default: the first checker's).
    Returns the results and timings {"search_s", "total_s"}.
    """
    from ..kernels import planners

    config = config or KernelPlannerConfig()
    t0 = time.perf_counter()
    check_batch("plan_batch", checkers, starts, goals, samplers)
    first = checkers[0]
    device = device or first.device
    samplers = samplers or [Sampler.uniform(robot.dof)] * len(checkers)
    backend = first.backend
    fields = [c.occupancy.distance_field() for c in checkers] if backend == "voxels" else None
    env_arrays = put_scenes([c.scene for c in checkers], device, backend, grid=first.grid, fields=fields,
                            voxel_margin=first.config.voxel_margin)
    robot_arrays = first.robot_arrays if first.device == device else put_robot(robot, device)
    range_ = config.range if config.range is not None else default_range(robot)
    engine = _Engine(planners, robot, config, range_, robot_arrays, env_arrays,
                     put_samplers(samplers, robot.dof, device, simd=bool(env_arrays.native)),
                     len(checkers), device)
    results: list[PlanResult | None] = [None] * len(checkers)
    prepared_s, prepared_g = np.zeros((len(checkers), robot.dof)), np.zeros((len(checkers), robot.dof))
    for i, c in enumerate(checkers):
        bad, reasons, s, g = _endpoint_failure(robot, c, starts[i], goals[i])
        if bad is not None:
            results[i] = PlanResult(problem=i, status=bad, time_s=0.0, joint_names=robot.joint_names, path=[],
                                    planner=f"{config.algorithm.value}:batch", seed=config.seed, reason=reasons)
        else:
            prepared_s[i], prepared_g[i] = s, g
    deadline = t0 + time_limit
    shortcutters: dict[int, PathShortcutter] = {}

    def finish(i, raw, _seeds):
        shortcutter = None
        if config.simplify:  # one per checker: batches repeat scenes (and retry unsolved problems)
            if id(checkers[i]) not in shortcutters:
                shortcutters[id(checkers[i])] = PathShortcutter(checkers[i], config.shortcut_rounds)
            shortcutter = shortcutters[id(checkers[i])]
        return finish_path(checkers[i], raw, prepared_s[i], prepared_g[i], shortcutter,
                           int(_derived_seeds([config.seed, i, 1])[0]))

    outcome = solve_loop(engine, prepared_s, prepared_g, [r is None for r in results],
                         lambda: time.perf_counter() >= deadline,
                         lambda a: _derived_seeds([config.seed, a], engine.batch), finish)
    search_s = outcome.search_s
    for i in np.flatnonzero([r is None for r in results]):
        assert not outcome.invalid[i], "the reset kernel and the checker disagree on the endpoints"
        path = outcome.paths[i]
        results[i] = PlanResult(problem=i, status=PlanStatus.EXACT_SOLUTION if path is not None else PlanStatus.TIMEOUT,
                                time_s=float(outcome.found_s[i]) if path is not None else search_s,  # search until found
                                joint_names=robot.joint_names, path=path if path is not None else [],
                                planner=f"{config.algorithm.value}:batch", seed=config.seed,
                                reason=[] if path is not None else [f"no solution within {time_limit:g} s"],
                                stats=outcome.stats[i])
    return results, {"search_s": search_s, "total_s": time.perf_counter() - t0}
