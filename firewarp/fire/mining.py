"""FIRE's self-supervised data: the experience database (Alg. 1) and similar pairs (Alg. 2).

Alg. 1, per solved training problem: shortcut the path (keep critical samples), TARGET(x_g, x_s),
decompose the workspace into local grids, CONTAINS over (grids x waypoints x projections) in one
Warp launch, and store <l : x_prev, x, x_next> with the projection index.

Deviation (labelled; `path_step` 0 turns it off): besides the critical samples, Alg. 1 also stores
mining-only path samples, points of the shortcut path every <= `path_step` (joint space) between
two critical samples, with those two critical samples as x_prev and x_next. Their entries only feed
Alg. 2 and training (the encoder's input, [lw, x_target, x_proj], does not hold the sample); the
retrievers never return them (`FireDatabase.retrieval_entries`). On Small-Shelf the critical samples
alone touch ~4.3 distinct occupied local grids per problem, too few for pairs (issue 19).

Alg. 2, mass-batched: candidate pairs come from sorting entries by (projection, lattice cell) and
looking up each entry's own cell and its 6 face neighbours (on the 8 cm lattice, ||v_i - v_j||_1 <=
lw_side holds exactly for those), then ||x_i - x_j|| < 10 sigma^2 is applied vectorised. The up to N
draws x_near ~ N(x_j, sigma^2) run as N rounds; each round checks every still-unresolved candidate
in one batch of Warp edge launches over all training workspaces at once (`EnvArrays` with one
environment per problem). Draws are a counter-based hash of (seed, i, j, k), so the result does not
depend on batching, ordering or the device.

sigma: the paper writes sigma^2 = 0.2 "the same as FLAME", whose code (KavrakiLab/pyre,
configs/flame_params*.yaml `sigma: 0.2`, scaling a standard normal) uses 0.2 as the standard
deviation. So the draws (TARGET's and x_near's) use the standard deviation `draw_sigma` = 0.2, and
the distance rule keeps the paper's number, 10 sigma^2 = 2.0 (= 10 x 0.2, read either way; 10 x
0.2^2 = 0.4 would leave no pair of two different problems on Small-Shelf).

SIM is a set of pairs of local primitives: entries with the same features (one problem's local grid:
[lw, x_target, x_proj] do not depend on the projection or the sample) are one primitive, so the
stored similar pairs are the distinct unordered pairs of two different primitives Alg. 2 found
(`primitive_pairs`); the ordered entry pairs behind them are counted in the statistics.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field, fields
from typing import Callable

import numpy as np

from .database import FireDatabase
from .primitives import LW_SIDE_VOXELS, Projector, contains, local_grids, x_proj

# Lattice offsets with ||d||_1 <= 1 cell: the cell itself and its 6 face neighbours.
NEIGHBOUR_OFFSETS = np.array([[0, 0, 0], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]],
                             np.int64)
# Deviation (`neighbourhood="cube"`): every grid with ||d||_inf <= 1 cell (27 cells).
CUBE_OFFSETS = np.array([[a, b, c] for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)], np.int64)
NEIGHBOURHOODS = {"face": NEIGHBOUR_OFFSETS, "cube": CUBE_OFFSETS}
# Defaults of settings a database written before they existed was mined without.
_LEGACY = {"path_step": 0.0, "neighbourhood": "face"}


@dataclass
class MiningStats:
    """What one run of Alg. 2 found and where its time went (seconds); stored in `db.meta["pair_stats"]`."""

    pair_problems: int = 0
    entries: int = 0  # database entries of the pair problems
    lattice_candidates: int = 0  # ordered entry pairs (i != j) in one neighbourhood of the lattice
    candidates: int = 0  # ... of those within 10 sigma^2 in joint space
    similar_entry_pairs: int = 0  # candidates VALID accepted
    similar: int = 0  # distinct unordered pairs of two primitives (SIM)
    similar_cross_problem: int = 0  # ... of two different problems
    primitives: int = 0  # distinct primitives of the pair problems
    dissimilar: int = 0
    valid_config_checks: int = 0
    valid_edge_checks: int = 0
    candidate_s: float = 0.0
    valid_s: float = 0.0
    upload_s: float = 0.0
    device: str = ""
    partitions: int = 0  # VALID partitions by problem (0: one batch over every workspace)
    workers: list[dict] = field(default_factory=list)  # per worker: parallel.Throughput.as_dicts()

    @property
    def candidates_per_s(self) -> float:
        return self.lattice_candidates / self.candidate_s if self.candidate_s > 0 else 0.0

    @property
    def edge_checks_per_s(self) -> float:
        return self.valid_edge_checks / self.valid_s if self.valid_s > 0 else 0.0

    @classmethod
    def from_dict(cls, data: dict) -> "MiningStats":
        """From `to_dict`'s form (a database's `meta["pair_stats"]`); the rates are recomputed."""
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in names})

    def to_dict(self) -> dict:
        """JSON-ready, with the rates (the form `db info` prints)."""
        out = asdict(self)
        for key in ("candidate_s", "valid_s", "upload_s"):
            out[key] = round(out[key], 4)
        out["candidates_per_s"] = round(self.candidates_per_s)
        out["edge_checks_per_s"] = round(self.edge_checks_per_s)
        out["config_checks_per_s"] = round(self.valid_config_checks / self.valid_s) if self.valid_s > 0 else 0
        return out


@dataclass(frozen=True)
class MiningConfig:
    sigma2: float = 0.2  # the paper's sigma^2, in Alg. 2's distance rule ||x_i - x_j|| < 10 sigma^2
    draw_sigma: float = 0.2  # standard deviation of TARGET's and x_near's draws (FLAME's code `sigma`)
    target_samples: int = 100  # TARGET: samples drawn near each of x_g and x_s
    near_draws: int = 100  # Alg. 2: up to N draws x_near ~ N(x_j, sigma^2) per candidate pair (paper: N unstated)
    distance_factor: float = 10.0  # Alg. 2: ||x_i - x_j|| < distance_factor * sigma2
    shortcut_rounds: int = 0  # random partial shortcuts after greedy vertex shortcutting (Alg. 1 l. 1)
    path_step: float = 0.2  # mining-only path samples every <= this between critical samples; 0: none (deviation)
    neighbourhood: str = "face"  # Alg. 2 l. 4: "face" = ||v_i - v_j||_1 <= lw_side (paper); "cube" (deviation)
    side_voxels: int = LW_SIDE_VOXELS
    pair_problems: int | None = None  # mine pairs among the first K problems (None: all)
    dissimilar_ratio: float = 1.0  # dissimilar pairs per similar pair ("equal in number")
    resolution: float = 1.0 / 32.0  # VALID's edge resolution (joint-space distance between checks)
    batch: int = 1 << 16  # candidates per VALID launch
    seed: int = 0

    def __post_init__(self):
        if self.neighbourhood not in NEIGHBOURHOODS:
            raise ValueError(f"neighbourhood must be one of {sorted(NEIGHBOURHOODS)}, got {self.neighbourhood!r}")
        if not self.path_step >= 0 or not self.draw_sigma > 0 or not self.sigma2 > 0:
            raise ValueError("need path_step >= 0, draw_sigma > 0 and sigma2 > 0")

    @classmethod
    def from_dict(cls, data: dict) -> "MiningConfig":
        """A stored config; settings it predates get the values it was mined with."""
        known = {k: v for k, v in data.items() if k in cls.__dataclass_fields__}
        legacy = {k: v for k, v in _LEGACY.items() if k not in known}
        if "draw_sigma" not in known and "sigma2" in known:
            legacy["draw_sigma"] = math.sqrt(float(known["sigma2"]))
        return cls(**{**legacy, **known})


# ---------------------------------------------------------------------------------- Alg. 1
def choose_target(checker, start, goal, cfg: MiningConfig, rng: np.random.Generator) -> tuple[np.ndarray, bool]:
    """TARGET(x_g, x_s): the endpoint whose Gaussian neighbourhood has more samples in collision with
    the workspace (self-collision and limits aside; samples are clamped to the limits). Ties: x_g."""
    robot = checker.robot
    sigma = cfg.draw_sigma
    ends = np.stack([goal, start])
    draws = ends[:, None, :] + sigma * rng.standard_normal((2, cfg.target_samples, robot.dof))
    draws = np.clip(draws, robot.lower, robot.upper).reshape(-1, robot.dof)
    hits = (checker.clearance(draws) <= 0).reshape(2, cfg.target_samples).sum(1)
    is_goal = bool(hits[0] >= hits[1])
    return (np.asarray(goal, np.float64) if is_goal else np.asarray(start, np.float64)), is_goal


def path_samples(critical: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The critical samples (C, D) and, when step > 0, points of the path every <= step between them,
    in path order: (samples (S, D), is_critical (S,), segment (S,): index of the critical sample at
    or before each sample)."""
    critical = np.asarray(critical, np.float64)
    if step <= 0 or len(critical) < 2:
        c = len(critical)
        return critical, np.ones(c, bool), np.arange(c)
    d = np.linalg.norm(np.diff(critical, axis=0), axis=1)
    pieces = np.maximum(1, np.ceil(d / step)).astype(np.int64)  # sub-segments of each segment
    segment = np.r_[np.repeat(np.arange(len(d)), pieces), len(d)]
    t = np.r_[np.arange(pieces.sum()) - np.repeat(np.cumsum(pieces) - pieces, pieces), 0] / np.r_[
        np.repeat(pieces, pieces), 1]
    a = critical[segment]
    b = critical[np.minimum(segment + 1, len(critical) - 1)]
    samples = a + t[:, None] * (b - a)
    is_critical = t == 0
    samples[is_critical] = critical  # exact copies
    return samples, is_critical, segment


def process_experience(checker, start, goal, path, cfg: MiningConfig, rng: np.random.Generator) -> dict:
    """Alg. 1 for one problem: returns target, target_is_goal, samples (W, D), critical (W,) (False:
    a mining-only path sample), entries (columns)."""
    from ..planning.shortcut import PathShortcutter

    path = np.asarray(path, np.float64)
    if path.ndim != 2 or path.shape[1] != checker.robot.dof or len(path) < 2:
        raise ValueError(f"a training path must be (N >= 2, {checker.robot.dof}), got {path.shape}")
    seed = int(rng.integers(2**31 - 1)) if cfg.shortcut_rounds else 0  # greedy alone draws nothing
    critical = PathShortcutter(checker, cfg.shortcut_rounds, verify=False)(path, seed)
    samples, is_critical, segment = path_samples(critical, cfg.path_step)
    target, is_goal = choose_target(checker, np.asarray(start, np.float64), np.asarray(goal, np.float64), cfg, rng)
    if cfg.side_voxels != LW_SIDE_VOXELS:
        raise ValueError(f"local grids are {LW_SIDE_VOXELS}^3 voxels (a 64-bit code), not {cfg.side_voxels}^3")
    grids = local_grids(checker.packed_occupancy)  # (= decompose(checker.occupancy), without the dense grid)
    projector = Projector(checker)
    points = projector(samples)  # (W, P, 3)
    inside = contains(grids.centers, points, grids.side, device=checker.device)  # (G, W, P)
    g, w, p = np.nonzero(inside)
    target_points = projector(target[None])
    xp = x_proj(grids.centers[g], target_points)
    # x_prev, x_next: the neighbouring critical samples of a critical sample (the ends for the ends),
    # the two critical samples around a path sample.
    rows = np.flatnonzero(is_critical)
    c = segment[w]
    last = len(rows) - 1
    prev = np.where(is_critical[w], rows[np.maximum(c - 1, 0)], rows[c])
    entries = {"key": grids.keys[g], "code": grids.codes[g], "proj": p, "x_proj": xp, "sample": w,
               "prev": prev, "next": rows[np.minimum(c + 1, last)]}
    return {"target": target, "target_is_goal": is_goal, "samples": samples, "critical": is_critical,
            "entries": entries, "num_grids": len(grids)}


# ---------------------------------------------------------------------------------- Alg. 2
def _splitmix64(x: np.ndarray) -> np.ndarray:
    with np.errstate(over="ignore"):
        z = x + np.uint64(0x9E3779B97F4A7C15)
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        return z ^ (z >> np.uint64(31))


def gaussian_draws(seed: int, i, j, k: int, dof: int) -> np.ndarray:
    """Standard normal (n, dof) for candidate pairs (i, j), draw k: a pure function of (seed, i, j, k)."""
    i = np.asarray(i, np.uint64)
    j = np.asarray(j, np.uint64)
    with np.errstate(over="ignore"):
        h = _splitmix64(_splitmix64(_splitmix64(np.uint64(seed) + i) + j) + np.uint64(k))
        counters = h[:, None] + np.arange(2 * dof, dtype=np.uint64)[None, :] * np.uint64(0xD1B54A32D192ED03)
        u = (_splitmix64(counters) >> np.uint64(11)).astype(np.float64) * (1.0 / (1 << 53))
    u1, u2 = 1.0 - u[:, :dof], u[:, dof:]  # u1 in (0, 1]
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)


def near_draws(db: FireDatabase, robot, i, j, k: int, cfg: MiningConfig) -> np.ndarray:
    """x_near ~ N(x_j, draw_sigma^2 I) for candidates (i, j), draw k, clamped to the joint limits."""
    return _near(db.samples[db.entry_sample[j]], robot, i, j, k, cfg)


def _near(xj: np.ndarray, robot, i, j, k: int, cfg: MiningConfig) -> np.ndarray:
    near = xj + cfg.draw_sigma * gaussian_draws(cfg.seed, i, j, k, robot.dof)
    return np.clip(near, robot.lower, robot.upper)


def _edge_steps(a32: np.ndarray, b32: np.ndarray, resolution: float) -> np.ndarray:
    """As `Checker.edge_steps` on float32 endpoints."""
    d = np.linalg.norm(b32.astype(np.float64) - a32.astype(np.float64), axis=-1)
    return np.maximum(1, np.ceil(d / resolution)).astype(np.int32)


def candidate_pairs(db: FireDatabase, rows: np.ndarray, cfg: MiningConfig, chunk: int = 1 << 20,
                    stats: MiningStats | None = None) -> np.ndarray:
    """(C, 2) entry pairs (i, j), i != j, among `rows` with SAME_PROJ, ||v_i - v_j||_1 <= lw_side (or
    the cube of 27 cells, `cfg.neighbourhood`) and ||x_i - x_j|| < distance_factor * sigma2; sorted
    by (i, j). stats: lattice_candidates (i != j pairs of the neighbourhood), candidates."""
    rows = np.asarray(rows, np.int64)
    stats = stats if stats is not None else MiningStats()
    if len(rows) < 2:
        stats.lattice_candidates = stats.candidates = 0
        return np.zeros((0, 2), np.int64)
    keys = db.entry_key[rows].astype(np.int64)
    lo = keys.min(0) - 1
    span = keys.max(0) - lo + 2
    proj = db.entry_proj[rows].astype(np.int64)

    def cell_id(k, p):
        k = k - lo
        return ((p * span[0] + k[..., 0]) * span[1] + k[..., 1]) * span[2] + k[..., 2]

    own = cell_id(keys, proj)
    order = np.argsort(own, kind="stable")
    sorted_ids = own[order]
    x = db.samples[db.entry_sample[rows]]
    limit = cfg.distance_factor * cfg.sigma2
    found, lattice = [], 0
    for offset in NEIGHBOURHOODS[cfg.neighbourhood]:
        query = cell_id(keys + offset, proj)
        first = np.searchsorted(sorted_ids, query, side="left")
        count = np.searchsorted(sorted_ids, query, side="right") - first
        # Emit in chunks of about `chunk` candidates to bound memory.
        cum = np.cumsum(count)
        start_a = 0
        while start_a < len(rows):
            base = cum[start_a - 1] if start_a else 0
            stop_a = max(start_a + 1, int(np.searchsorted(cum, base + chunk, side="right")))
            a = np.arange(start_a, stop_a)
            start_a = stop_a
            c = count[a]
            if c.sum() == 0:
                continue
            ia = np.repeat(a, c)
            within = np.arange(len(ia)) - np.repeat(np.cumsum(c) - c, c)
            jb = order[np.repeat(first[a], c) + within]
            keep = ia != jb
            ia, jb = ia[keep], jb[keep]
            lattice += len(ia)
            d = np.linalg.norm(x[ia] - x[jb], axis=1)
            keep = d < limit
            found.append(np.stack([rows[ia[keep]], rows[jb[keep]]], 1))
    pairs = np.concatenate(found) if found else np.zeros((0, 2), np.int64)
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    stats.lattice_candidates, stats.candidates = int(lattice), int(len(pairs))
    return pairs


class ValidChecker:
    """VALID(x_prev_i, x_near, x_next_i) for many candidates over many workspaces (Warp)."""

    def __init__(self, robot, scenes, backend: str = "primitives", device: str | None = None,
                 resolution: float = 1.0 / 32.0, batch: int = 1 << 16, blocked: bool | None = None):
        """`blocked`: every check fails; None: whether the robot's fixed links collide with scenes[0]
        (a partition of the workspaces passes the whole set's answer)."""
        from ..collision import Checker
        from ..kernels import mining
        from ..upload import put_scenes

        if not scenes:
            raise ValueError("VALID needs at least one workspace")
        self.robot, self.resolution, self.batch = robot, resolution, batch
        base = Checker(robot, scenes[0], backend=backend, device=device)
        self.wp, self.device = base.wp, base.device
        self._mining = mining
        self._robot_arrays = base.robot_arrays
        self._env = put_scenes(scenes, self.device, backend, grid=base.grid, voxel_margin=base.config.voxel_margin)
        self._static = bool(base.static_collisions) if blocked is None else bool(blocked)
        self.wp.load_module(mining, device=self.device)

    def __call__(self, env, samples, prev_rows, next_rows, near) -> tuple[np.ndarray, np.ndarray]:
        """-> (valid bool (C,), configurations checked (C,)); `samples` is the waypoint table."""
        wp, dof = self.wp, self.robot.dof
        n = len(near)
        valid = np.zeros(n, bool)
        checks = np.zeros(n, np.int64)
        if n == 0:
            return valid, checks
        samples32 = np.asarray(samples, np.float32)
        table = wp.array(samples32, dtype=float, device=self.device)
        near32 = np.asarray(near, np.float32)
        steps_prev = _edge_steps(samples32[prev_rows], near32, self.resolution)
        steps_next = _edge_steps(near32, samples32[next_rows], self.resolution)
        cuda = self.device.startswith("cuda")
        for s in range(0, n, self.batch):
            e = min(n, s + self.batch)
            m = e - s
            rows = m if cuda else 1
            arr = lambda a, dt=wp.int32: wp.array(np.ascontiguousarray(a[s:e]), dtype=dt, device=self.device)
            out = wp.empty(m, dtype=wp.int32, device=self.device)
            count = wp.empty(m, dtype=wp.int32, device=self.device)
            wp.launch(self._mining.valid_draws_kernel, dim=m,
                      inputs=[self._robot_arrays, self._env, arr(np.asarray(env, np.int32)), table,
                              arr(np.asarray(prev_rows, np.int32)), arr(np.asarray(next_rows, np.int32)),
                              wp.array(near32[s:e], dtype=float, device=self.device),
                              arr(steps_prev), arr(steps_next),
                              wp.empty((rows, dof), dtype=float, device=self.device),
                              wp.empty((rows, len(self.robot.link_names)), dtype=wp.transform, device=self.device),
                              wp.empty((rows, self.robot.num_spheres + len(self.robot.link_names)),
                                       dtype=wp.vec3, device=self.device)],
                      outputs=[count, out], device=self.device)
            valid[s:e] = out.numpy().astype(bool)
            checks[s:e] = count.numpy()
        if self._static:
            valid[:] = False
        return valid, checks


def mine_similar(db: FireDatabase, rows: np.ndarray, valid: ValidChecker, env_of_problem: np.ndarray,
                 cfg: MiningConfig, stats: MiningStats | None = None,
                 progress: Callable[[int, int], None] | None = None) -> np.ndarray:
    """Alg. 2: (Ns, 2) similar entry pairs (i, j) among `rows`, sorted.

    `env_of_problem[r]` is the environment index (in `valid`'s uploaded workspaces) of problem row r.
    """
    stats = stats if stats is not None else MiningStats()
    t0 = time.perf_counter()
    cand = candidate_pairs(db, rows, cfg, stats=stats)
    stats.candidate_s = time.perf_counter() - t0
    i, j = cand[:, 0], cand[:, 1]
    t1 = time.perf_counter()
    similar, checks, edges = valid_rounds(i, j, db.samples, db.entry_sample[j], db.entry_prev[i], db.entry_next[i],
                                          env_of_problem[db.entry_problem[i]], valid, cfg, progress)
    stats.valid_s, stats.valid_config_checks, stats.valid_edge_checks = time.perf_counter() - t1, checks, edges
    stats.similar_entry_pairs = int(similar.sum())
    return cand[similar]


def valid_rounds(i, j, samples, j_rows, prev_rows, next_rows, env, valid: ValidChecker, cfg: MiningConfig,
                 progress: Callable[[int, int], None] | None = None) -> tuple[np.ndarray, int, int]:
    """Alg. 2's up to N rounds of draws for candidates (i, j): -> (similar (C,) bool, configurations
    checked, edges checked). x_j, x_prev_i, x_next_i are `samples[j_rows]`, `samples[prev_rows]`,
    `samples[next_rows]`; `env` is each candidate's workspace in `valid`."""
    similar = np.zeros(len(i), bool)
    active = np.arange(len(i))
    checks = edges = 0
    for k in range(cfg.near_draws):
        if len(active) == 0:
            break
        ia, ja = i[active], j[active]
        near = _near(samples[j_rows[active]], valid.robot, ia, ja, k, cfg)
        ok, n_checks = valid(env[active], samples, prev_rows[active], next_rows[active], near)
        checks += int(n_checks.sum())
        edges += len(ia)  # edge 1 of every candidate ...
        # ... and edge 2 of those whose edge 1 was free: either ok, or it failed past edge 1's checks.
        first_steps = _edge_steps(samples[prev_rows[active]].astype(np.float32), near.astype(np.float32),
                                  cfg.resolution) + 1
        edges += int(np.sum(ok | (n_checks > first_steps)))
        similar[active[ok]] = True
        active = active[~ok]
        if progress:
            progress(k + 1, int(similar.sum()))
    return similar, checks, edges


# ------------------------------------------------------------- Alg. 2 partitioned by problem
@dataclass(frozen=True)
class ValidPartition:
    """The VALID checks of the candidates whose entry i lies in problem rows `problems`, with what
    they read: their workspaces and the waypoints they use (a compact copy of the sample table)."""

    problems: np.ndarray  # problem rows (environment e = scenes[e])
    scenes: list
    index: np.ndarray  # these candidates' positions in the sorted candidate list
    i: np.ndarray
    j: np.ndarray
    samples: np.ndarray  # (U, D) waypoints, the rows below index into it
    j_rows: np.ndarray
    prev_rows: np.ndarray
    next_rows: np.ndarray
    env: np.ndarray


@dataclass(frozen=True)
class PartitionResult:
    similar: np.ndarray  # (C_p,) bool, in the partition's candidate order
    checks: int
    edges: int
    upload_s: float
    device: str


@dataclass(frozen=True)
class ValidWork:
    """Runs one `ValidPartition` (what `parallel.map_tasks` sends a worker)."""

    robot: object
    cfg: MiningConfig
    backend: str
    device: str | None
    blocked: bool  # the whole set's static-collision answer (`ValidChecker`)

    def __call__(self, part: ValidPartition) -> PartitionResult:
        t0 = time.perf_counter()
        valid = ValidChecker(self.robot, part.scenes, backend=self.backend, device=self.device,
                             resolution=self.cfg.resolution, batch=self.cfg.batch, blocked=self.blocked)
        upload_s = time.perf_counter() - t0
        similar, checks, edges = valid_rounds(part.i, part.j, part.samples, part.j_rows, part.prev_rows,
                                              part.next_rows, part.env, valid, self.cfg)
        return PartitionResult(similar, checks, edges, upload_s, valid.device)


def partition_candidates(db: FireDatabase, cand: np.ndarray, scenes: dict, parts: int) -> list[ValidPartition]:
    """Split candidates (sorted (C, 2)) by the problem of entry i into at most `parts` runs of
    consecutive problem rows with about equal numbers of candidates."""
    problem = db.entry_problem[cand[:, 0]].astype(np.int64)
    rows, counts = np.unique(problem, return_counts=True)
    if len(rows) == 0:
        return []
    cuts = np.searchsorted(np.cumsum(counts), np.linspace(0, counts.sum(), min(parts, len(rows)) + 1)[1:-1],
                           side="right")
    out = []
    for group in np.split(rows, np.unique(cuts)):
        if len(group) == 0:
            continue
        index = np.flatnonzero(np.isin(problem, group))
        i, j = cand[index, 0], cand[index, 1]
        wanted = [db.entry_sample[j], db.entry_prev[i], db.entry_next[i]]
        used = np.unique(np.concatenate(wanted))
        j_rows, prev_rows, next_rows = (np.searchsorted(used, w) for w in wanted)
        env = np.searchsorted(group, problem[index]).astype(np.int32)
        out.append(ValidPartition(group, [scenes[int(r)] for r in group], index, i, j, db.samples[used],
                                  j_rows, prev_rows, next_rows, env))
    return out


def mine_similar_partitioned(db: FireDatabase, rows: np.ndarray, scenes: dict, robot, cfg: MiningConfig,
                             executor, backend: str = "primitives", device: str | None = None,
                             stats: MiningStats | None = None,
                             progress: Callable[[int, int], None] | None = None) -> np.ndarray:
    """`mine_similar` with the VALID checks partitioned by problem and run on `executor`
    (`parallel`). Every draw is a function of (seed, i, j, k) and every check reads only its
    candidate's own workspace, so the pairs equal the one-process ones whatever the partitions,
    their order or the workers. `progress(done, partitions)` after each partition."""
    from ..collision import Checker
    from ..parallel import Throughput, map_tasks

    stats = stats if stats is not None else MiningStats()
    t0 = time.perf_counter()
    cand = candidate_pairs(db, rows, cfg, stats=stats)
    stats.candidate_s = time.perf_counter() - t0
    t1 = time.perf_counter()
    if not scenes:
        raise ValueError("VALID needs at least one workspace")
    first = Checker(robot, scenes[min(scenes)], backend=backend, device=device)
    blocked = bool(first.static_collisions)
    parts = partition_candidates(db, cand, scenes, 4 * executor.workers)
    similar = np.zeros(len(cand), bool)
    checks = edges = 0
    upload_s, devices, throughput = 0.0, set(), Throughput()
    for n, finished in enumerate(map_tasks(ValidWork(robot, cfg, backend, device, blocked), parts, executor), 1):
        part, result = finished.task, finished.result
        similar[part.index] = result.similar
        checks, edges = checks + result.checks, edges + result.edges
        upload_s += result.upload_s
        devices.add(result.device)
        throughput.add(finished)
        if progress:
            progress(n, len(parts))
    stats.valid_s, stats.valid_config_checks, stats.valid_edge_checks = time.perf_counter() - t1, checks, edges
    stats.similar_entry_pairs, stats.upload_s = int(similar.sum()), upload_s
    stats.device, stats.partitions = ",".join(sorted(devices)) or first.device, len(parts)
    stats.workers = throughput.as_dicts()
    return cand[similar]


def primitive_ids(db: FireDatabase) -> np.ndarray:
    """(E,) int64 in [0, U): entries with the same id have the same encoder features, [lw, x_target,
    x_proj] of one problem's local grid (neither the projection nor the sample is part of them)."""
    if db.num_entries == 0:
        return np.zeros(0, np.int64)
    features = np.ascontiguousarray(db.entry_features())  # (as FireRetriever groups them)
    rows = features.view(np.dtype((np.void, features.dtype.itemsize * features.shape[1]))).ravel()
    return np.unique(rows, return_inverse=True)[1].ravel().astype(np.int64)


def primitive_pairs(db: FireDatabase, pairs: np.ndarray) -> np.ndarray:
    """Entry pairs -> the distinct unordered pairs of two different primitives among them, each as
    (i, j), i < j, the first entry of each primitive; sorted."""
    pid = primitive_ids(db)
    _, first = np.unique(pid, return_index=True)
    p = first[pid[np.asarray(pairs, np.int64).reshape(-1, 2)]]  # each entry -> its primitive's first entry
    p = np.sort(p[p[:, 0] != p[:, 1]], axis=1)
    return np.unique(p, axis=0) if len(p) else np.zeros((0, 2), np.int64)


def sample_dissimilar(rows: np.ndarray, count: int, exclude: np.ndarray, seed: int,
                      num_entries: int, unordered: bool = False) -> np.ndarray:
    """`count` random distinct pairs (i, j), i != j, of `rows`, none of them in `exclude`; with
    `unordered`, pairs (i, j) with i < j, and (j, i) in `exclude` excludes (i, j) too."""
    rows = np.asarray(rows, np.int64)
    if count <= 0 or len(rows) < 2:
        return np.zeros((0, 2), np.int64)
    rng = np.random.default_rng([seed, 0xD15])
    banned = np.asarray(exclude, np.int64).reshape(-1, 2)
    if unordered:
        banned = np.unique(np.sort(banned, axis=1), axis=0) if len(banned) else banned
    banned = banned[:, 0] * num_entries + banned[:, 1]
    chosen = np.zeros(0, np.int64)
    possible = len(rows) * (len(rows) - 1) // (2 if unordered else 1) - len(banned)
    count = min(count, max(possible, 0))
    for _ in range(100):
        need = count - len(chosen)
        if need <= 0:
            break
        draw = rows[rng.integers(0, len(rows), size=(2 * need + 16, 2))]
        draw = draw[draw[:, 0] != draw[:, 1]]
        if unordered:
            draw = np.sort(draw, axis=1)
        key = draw[:, 0] * num_entries + draw[:, 1]
        key = key[~np.isin(key, banned) & ~np.isin(key, chosen)]
        _, first = np.unique(key, return_index=True)
        chosen = np.r_[chosen, key[np.sort(first)][:need]]
    return np.stack([chosen // num_entries, chosen % num_entries], 1)


def mine_pairs(db: FireDatabase, scenes: dict, robot, cfg: MiningConfig, backend: str = "primitives",
               device: str | None = None, progress: Callable[[str, int, int], None] | None = None,
               executor=None) -> MiningStats:
    """Mine similar (Alg. 2) and dissimilar pairs into `db` among the first `cfg.pair_problems`
    problems. `scenes[row]` is the Scene of problem row `row`. Returns what it found (also in
    `db.meta["pair_stats"]`).

    Without `executor`, VALID runs here over every workspace at once (`progress("draws", k,
    similar)`); with one (`parallel.Serial/Processes/RayCluster`), partitioned by problem on it
    (`mine_similar_partitioned`, `progress("partitions", done, partitions)`), to the same pairs."""
    n = db.num_problems if cfg.pair_problems is None else min(cfg.pair_problems, db.num_problems)
    pair_rows = np.arange(n)
    rows = np.flatnonzero(np.isin(db.entry_problem, pair_rows))
    stats = MiningStats(pair_problems=int(n), entries=int(len(rows)))
    if executor is not None:
        entry_pairs = mine_similar_partitioned(db, rows, {r: scenes[r] for r in pair_rows}, robot, cfg, executor,
                                               backend=backend, device=device, stats=stats,
                                               progress=(lambda k, m: progress("partitions", k, m)) if progress
                                               else None)
    else:
        env_of_problem = np.full(db.num_problems, -1, np.int32)
        env_of_problem[pair_rows] = np.arange(n, dtype=np.int32)
        t0 = time.perf_counter()
        valid = ValidChecker(robot, [scenes[r] for r in pair_rows], backend=backend, device=device,
                             resolution=cfg.resolution, batch=cfg.batch)
        stats.upload_s, stats.device = time.perf_counter() - t0, valid.device
        entry_pairs = mine_similar(db, rows, valid, env_of_problem, cfg, stats,
                                   progress=(lambda k, s: progress("draws", k, s)) if progress else None)
    similar = primitive_pairs(db, entry_pairs)
    pid = primitive_ids(db)
    _, first = np.unique(pid[rows], return_index=True)
    primitives = rows[first]  # one entry per distinct primitive of the pair problems
    dissimilar = sample_dissimilar(primitives, int(round(cfg.dissimilar_ratio * len(similar))), similar, cfg.seed,
                                   db.num_entries, unordered=True)
    db.similar, db.dissimilar = similar.astype(np.int32), dissimilar.astype(np.int32)
    db.pair_problems = pair_rows.astype(np.int32)
    cross = db.entry_problem[similar[:, 0]] != db.entry_problem[similar[:, 1]] if len(similar) else np.zeros(0, bool)
    stats.similar, stats.similar_cross_problem = int(len(similar)), int(cross.sum())
    stats.primitives, stats.dissimilar = int(len(primitives)), int(len(dissimilar))
    db.meta["pair_stats"] = stats.to_dict()
    return stats


def config_dict(cfg: MiningConfig) -> dict:
    return asdict(cfg)


# ---------------------------------------------------------------------------------- whole runs
def read_paths(path) -> list[dict]:
    """Solved records of a paths.jsonl file (`problem`, `status` == exact_solution, `path`)."""
    import json
    from pathlib import Path

    records = []
    for lineno, line in enumerate(Path(path).read_text().splitlines(), start=1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except ValueError as exc:
            raise ValueError(f"{path}:{lineno}: not JSON ({exc})") from None
        if not isinstance(rec, dict) or "problem" not in rec or "status" not in rec:
            raise ValueError(f"{path}:{lineno}: a record needs 'problem' and 'status'")
        if isinstance(rec["problem"], bool) or not str(rec["problem"]).isdigit():
            raise ValueError(f"{path}:{lineno}: problem must be a problem id, got {rec['problem']!r}")
        records.append(rec)
    latest = {}
    for rec in records:  # the last record of a problem wins (resumed runs)
        latest[int(rec["problem"])] = rec
    # Solved and, where `firewarp solve` re-checked it densely, valid: Alg. 1 learns from valid paths only.
    return [r for r in latest.values() if r["status"] == "exact_solution" and r.get("path") and r.get("valid", True)]


def record_path(rec: dict, robot) -> np.ndarray:
    try:
        path = np.asarray(rec["path"], np.float64)
    except (TypeError, ValueError):
        path = np.zeros(0)
    names = tuple(rec.get("joint_names") or robot.joint_names)
    if path.ndim != 2 or path.shape[1] != len(names) or len(path) < 2 or not np.isfinite(path).all():
        raise ValueError(f"problem {rec['problem']}: the path is not N >= 2 waypoints of {len(names)} finite "
                         f"joint values")
    if names != tuple(robot.joint_names):
        if sorted(names) != sorted(robot.joint_names):
            raise ValueError(f"problem {rec['problem']}: joint_names {list(names)} do not match the robot")
        path = path[:, [names.index(j) for j in robot.joint_names]]
    return path


def new_problems(db: FireDatabase, problems, paths, robot, backend: str, device: str | None, seed: int,
                 progress: Callable[[dict], None] | None = None):
    """(problem, path, its source, a Checker of its scene, its generator default_rng([seed, id])) for each
    problem not yet in `db` (FIRE's and FLAME's Alg. 1); the others are reported as {"skipped": id}."""
    from ..collision import Checker

    for problem, path in zip(problems, paths):
        source = str(problem.files.scene.resolve()) if problem.files else f"problem-{problem.id}"
        if db.problem_row(source, problem.id) is not None:
            if progress:
                progress({"skipped": problem.id})
            continue
        checker = Checker(robot, problem.scene, backend=backend, device=device)
        yield problem, path, source, checker, np.random.default_rng([seed, int(problem.id)])


def add_experiences(db: FireDatabase, problems, paths, robot, cfg: MiningConfig, backend: str = "primitives",
                    device: str | None = None, progress: Callable[[dict], None] | None = None) -> dict:
    """Alg. 1 for each (problem, path): append its entries to `db`. Returns {row: Scene} of the added
    problems (for pair mining) and skips problems already in the database."""
    scenes = {}
    for problem, path, source, checker, rng in new_problems(db, problems, paths, robot, backend, device, cfg.seed,
                                                            progress):
        out = process_experience(checker, problem.start, problem.goal, path, cfg, rng)
        row = db.add_problem(problem.id, source, out["target"], out["target_is_goal"], out["samples"],
                             out["entries"], critical=out["critical"])
        scenes[row] = problem.scene
        if progress:
            progress({"problem": problem.id, "entries": len(out["entries"]["proj"]), "grids": out["num_grids"],
                      "samples": int(out["critical"].sum()), "path_samples": int((~out["critical"]).sum())})
    return scenes
