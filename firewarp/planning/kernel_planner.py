"""Host side of the Warp kernel planners (RRT-Connect, BiEST): set-up, chunked solve, paths.

The planning loop runs inside one kernel launch per chunk of iterations; between chunks the host
checks the termination condition, so time limits hold to within one chunk (a few ms at most).
A found path is shortcut with batched edge checks and then re-validated densely (no sphere moves
more than 1 cm between checked configurations) before it is reported; a path that fails the dense
check is discarded and the search restarts within the remaining time.
"""

from __future__ import annotations

import enum
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..collision import Checker
from ..robot import JointLimitError, RobotModel
from .samplers import Sampler, upload_samplers
from .status import PlanResult, PlanStatus
from .validate import validate_path


class Algorithm(enum.Enum):
    RRT_CONNECT = "rrtc"
    BIEST = "biest"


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
    neighbor_fraction: float = 0.5  # BiEST: neighbourhood = 0.5 x range (OMPL)
    chunk_seconds: float = 0.002  # target duration of one launch
    simplify: bool = True
    shortcut_rounds: int = 10
    seed: int = 0

    @classmethod
    def from_dict(cls, data: dict) -> "KernelPlannerConfig":
        data = dict(data)
        if "algorithm" in data:
            data["algorithm"] = Algorithm(data["algorithm"])
        return cls(**data)


def default_range(robot: RobotModel) -> float:
    return SELF_CONFIG_RANGE_FRACTION * float(np.linalg.norm(robot.upper - robot.lower))


@dataclass
class _Trees:
    nodes: object
    parent: object
    node_value: object
    count: object
    weight_sum: object
    work: object
    link_pose: object
    sphere_world: object
    rng: object
    status: object
    connection: object
    stats: object
    checks: object


class KernelPlanner:
    """A Warp kernel planner for one robot in one scene (OMPL lifecycle: setup, solve, clear)."""

    def __init__(self, checker: Checker, sampler: Sampler | None = None,
                 config: KernelPlannerConfig | None = None):
        from ..kernels import collide, planners, sampling

        self.checker, self.robot = checker, checker.robot
        self.wp, self.device = checker.wp, checker.device
        self._planners, self._sampling, self._collide = planners, sampling, collide
        self.config = config or KernelPlannerConfig()
        self.sampler = sampler or Sampler.uniform(self.robot.dof)
        self._trees: _Trees | None = None
        self._chunk = 32
        self._seed_counter = 0

    @property
    def name(self) -> str:
        return f"{self.config.algorithm.value}:{self.sampler.name}"

    @property
    def range(self) -> float:
        return self.config.range if self.config.range is not None else default_range(self.robot)

    # ------------------------------------------------------------------ lifecycle
    def setup(self) -> "KernelPlanner":
        if self._trees is not None:
            return self
        wp, dev, cfg, dof = self.wp, self.device, self.config, self.robot.dof
        b = cfg.instances
        rows = 2 * b * cfg.max_nodes
        self._params = p = self._planners.PlannerParams()
        p.range, p.resolution, p.max_nodes = self.range, cfg.resolution, cfg.max_nodes
        p.dynamic_domain, p.balance = int(cfg.dynamic_domain), int(cfg.balance)
        p.dd_radius, p.dd_alpha, p.dd_min_radius = cfg.dd_radius, cfg.dd_alpha, cfg.dd_min_radius
        p.neighbor_range = cfg.neighbor_fraction * self.range
        self._sampler_arrays = upload_samplers(wp, self._sampling, [self.sampler] * b, dof, dev)
        self._trees = _Trees(
            nodes=wp.zeros((rows, dof), dtype=float, device=dev),
            parent=wp.zeros(rows, dtype=wp.int32, device=dev),
            node_value=wp.zeros(rows, dtype=float, device=dev),
            count=wp.zeros((b, 2), dtype=wp.int32, device=dev),
            weight_sum=wp.zeros((b, 2), dtype=float, device=dev),
            work=wp.zeros((3 * b, dof), dtype=float, device=dev),
            link_pose=wp.zeros((b, len(self.robot.link_names)), dtype=wp.transform, device=dev),
            sphere_world=wp.zeros((b, self.robot.num_spheres + len(self.robot.link_names)), dtype=wp.vec3,
                                  device=dev),
            rng=wp.zeros(b, dtype=wp.uint32, device=dev),
            status=wp.zeros(b, dtype=wp.int32, device=dev),
            connection=wp.zeros((b, 2), dtype=wp.int32, device=dev),
            stats=wp.zeros((b, self._planners.NUM_STATS), dtype=wp.int32, device=dev),
            checks=wp.zeros(b, dtype=wp.int32, device=dev),
        )
        tree_struct = self._planners.TreeArrays()
        for name in ("nodes", "parent", "node_value", "count", "weight_sum", "work", "link_pose", "sphere_world"):
            setattr(tree_struct, name, getattr(self._trees, name))
        self._tree_struct = tree_struct
        self._env_index = wp.zeros(b, dtype=wp.int32, device=dev)
        wp.load_module(self._planners, device=dev)
        return self

    def clear(self) -> None:
        """Forget the trees (the next solve starts afresh); allocations are kept."""
        self._seed_counter = 0

    def _reset(self, start: np.ndarray, goal: np.ndarray) -> None:
        wp, t, cfg = self.wp, self._trees, self.config
        b, n, dof = cfg.instances, cfg.max_nodes, self.robot.dof
        nodes = np.zeros((2 * b * n, dof), np.float32)
        for i in range(b):
            nodes[(2 * i) * n], nodes[(2 * i + 1) * n] = start, goal
        t.nodes.assign(nodes)
        first_value = 1.0e30 if cfg.algorithm is Algorithm.RRT_CONNECT else 0.0
        t.node_value.fill_(first_value)
        t.parent.fill_(-1)
        t.count.fill_(1)
        t.weight_sum.fill_(1.0)
        t.status.zero_()
        t.connection.zero_()
        t.stats.zero_()
        t.checks.zero_()
        self._seed_counter += 1
        seeds = np.random.default_rng([cfg.seed, self._seed_counter]).integers(1, 2**31 - 1, size=b)
        wp.launch(self._planners.seed_rng_kernel, dim=b, inputs=[wp.array(seeds.astype(np.int32), dtype=wp.int32,
                                                                          device=self.device)],
                  outputs=[t.rng], device=self.device)

    # ------------------------------------------------------------------ solving
    def solve(self, start, goal, time_limit: float = 10.0,
              terminate: Callable[[], bool] | None = None, problem=None) -> PlanResult:
        """Plan start -> goal until solved, `time_limit` seconds pass, or `terminate()` is true."""
        t0 = time.perf_counter()
        deadline = t0 + time_limit
        stop = (lambda: time.perf_counter() >= deadline or terminate()) if terminate else \
            (lambda: time.perf_counter() >= deadline)
        self.setup()
        stats = {"iterations": 0, "checks": 0, "mixture_samples": 0, "uniform_samples": 0,
                 "restarts": 0, "range": self.range, "tree_sizes": [0, 0]}

        def result(status, path=(), reason=()):
            return PlanResult(problem=problem, status=status, time_s=time.perf_counter() - t0,
                              joint_names=self.robot.joint_names, path=np.asarray(path, np.float64),
                              planner=self.name, seed=self.config.seed, reason=list(reason), stats=stats)

        try:
            start = self.robot.prepare_state(start)
        except JointLimitError as exc:
            return result(PlanStatus.INVALID_START, reason=[f"limit: {exc}"])
        try:
            goal = self.robot.prepare_state(goal)
        except JointLimitError as exc:
            return result(PlanStatus.INVALID_GOAL, reason=[f"limit: {exc}"])
        ok = self.checker.valid_states(np.stack([start, goal]))
        if not ok[0]:
            return result(PlanStatus.INVALID_START, reason=self.checker.explain(start))
        if not ok[1]:
            return result(PlanStatus.INVALID_GOAL, reason=self.checker.explain(goal))

        while not stop():
            self._reset(start, goal)
            winner = self._search(stop, stats)
            if winner is None:
                break
            path = self._extract_path(winner)
            path[0], path[-1] = start, goal
            if self.config.simplify:
                path = shortcut(self.checker, path, self.config.shortcut_rounds,
                                np.random.default_rng([self.config.seed, stats["restarts"]]))
            check = validate_path(path, start, goal, self.checker, self.robot)
            if check.valid:
                stats["waypoints"] = len(path)
                return result(PlanStatus.EXACT_SOLUTION, path)
            stats["restarts"] += 1  # a sub-resolution contact: search again with fresh trees
            stats.setdefault("dense_failures", []).append(check.describe())
        return result(PlanStatus.TIMEOUT, reason=[f"no solution within {time_limit:g} s"])

    def _search(self, stop, stats) -> int | None:
        """Launch chunks until an instance solves (returns its index) or `stop()`/full trees."""
        wp, t, cfg = self.wp, self._trees, self.config
        kernel = (self._planners.rrt_connect_kernel if cfg.algorithm is Algorithm.RRT_CONNECT
                  else self._planners.biest_kernel)
        c = self.checker
        winner = None
        while winner is None and not stop():
            t_launch = time.perf_counter()
            wp.launch(kernel, dim=cfg.instances,
                      inputs=[c.robot_arrays, c.env_arrays, self._sampler_arrays, self._params,
                              self._env_index, int(self._chunk), self._tree_struct, t.rng, t.status,
                              t.connection, t.stats, t.checks], device=self.device)
            status = t.status.numpy()
            elapsed = time.perf_counter() - t_launch
            # Adapt the chunk so one launch takes about chunk_seconds.
            self._chunk = int(np.clip(self._chunk * cfg.chunk_seconds / max(elapsed, 1e-6), 4, 1 << 16))
            solved = np.flatnonzero(status == self._planners.STATUS_SOLVED)
            if len(solved):
                winner = int(solved[0])
            elif np.all(status != self._planners.STATUS_RUNNING):
                break  # every instance ran out of tree memory
        s = t.stats.numpy().sum(0)
        stats["iterations"] += int(s[self._planners.STAT_ITERATIONS])
        stats["mixture_samples"] += int(s[self._planners.STAT_MIXTURE])
        stats["uniform_samples"] += int(s[self._planners.STAT_UNIFORM])
        stats["checks"] += int(t.checks.numpy().sum())
        stats["tree_sizes"] = t.count.numpy()[winner if winner is not None else 0].tolist()
        return winner

    def _extract_path(self, b: int) -> np.ndarray:
        t, n = self._trees, self.config.max_nodes
        nodes, parent = t.nodes.numpy().astype(np.float64), t.parent.numpy()
        ends = t.connection.numpy()[b]
        halves = []
        for tree in (0, 1):
            row, chain = int(ends[tree]), []
            while row >= 0:
                chain.append(nodes[row])
                row = int(parent[row])
            halves.append(chain)
        assert all(len(h) for h in halves) and (2 * b) * n <= ends[0] < (2 * b + 1) * n
        return np.array(halves[0][::-1] + halves[1])


def shortcut(checker: Checker, path: np.ndarray, rounds: int, rng: np.random.Generator,
             candidates: int = 16) -> np.ndarray:
    """Shorten a path with batched edge checks.

    First greedy vertex shortcutting (from each kept waypoint, jump to the farthest waypoint it can
    see; one launch per kept waypoint), then OMPL-style partial shortcuts between random points on
    the path: each round tests `candidates` pairs in one launch and keeps the best gain.
    """
    path = np.asarray(path, np.float64)
    kept, i = [path[0]], 0
    while i < len(path) - 1:
        far = np.arange(len(path) - 1, i + 1, -1)
        ok = checker.valid_edges(np.repeat(path[i][None], len(far), 0), path[far]) if len(far) else []
        i = int(far[np.argmax(ok)]) if np.any(ok) else i + 1
        kept.append(path[i])
    path = np.array(kept)
    for _ in range(rounds):
        seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
        total = np.r_[0.0, np.cumsum(seg)]
        if len(path) < 3 or total[-1] <= 0:
            break
        s = np.sort(rng.uniform(0, total[-1], size=(candidates, 2)), axis=1)
        ia = np.searchsorted(total, s[:, 0], side="right") - 1
        ib = np.searchsorted(total, s[:, 1], side="right") - 1
        keep = ib > ia  # points on the same segment gain nothing
        if not keep.any():
            continue
        s, ia, ib = s[keep], ia[keep], np.minimum(ib[keep], len(path) - 2)
        qa = path[ia] + ((s[:, 0] - total[ia]) / seg[ia])[:, None] * (path[ia + 1] - path[ia])
        qb = path[ib] + ((s[:, 1] - total[ib]) / seg[ib])[:, None] * (path[ib + 1] - path[ib])
        gain = (s[:, 1] - s[:, 0]) - np.linalg.norm(qb - qa, axis=1)
        ok = checker.valid_edges(qa, qb) & (gain > 1e-6)
        if not ok.any():
            continue
        k = int(np.argmax(np.where(ok, gain, -1)))
        path = np.concatenate([path[: ia[k] + 1], qa[k][None], qb[k][None], path[ib[k] + 1:]])
    return path
