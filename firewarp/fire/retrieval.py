"""Retrieving relevant experiences (seed paper Sec. IV-E) and the planners' sampler factory.

FIRE: every database primitive is embedded once and put in a K-D tree in Z. For a new problem the
non-empty local grids of its workspace each give two primitives (x_target = x_s and x_target = x_g);
their neighbours with ||z_i - z_j||^2 < R (R = 0.2 d_m) are retrieved and the critical samples of
the retrieved entries become a GMM (sigma^2 = 0.2) that the planner samples with probability
lambda = 0.5 (uniform otherwise). Nothing retrieved: uniform sampling.

What depends on the workspace alone (its local grids and the encoder's occupancy part of each, a row
of the encoder's code table) is built with the workspace, before the timed retrieval (`occupancy_s`,
which a query's total counts), and kept for the next queries there; a query then costs the
projections of its targets (one FK launch), the embedding of its primitives and the latent radius
union (`kernels/latent.py`, on the host). A near query (`RetrievalConfig.near`) over a checker that has
not built its workspace voxelises only the blocks near its targets, in one launch where the voxeliser
needs no host test (`PackedOccupancy.near_points`), timed as its occupancy; of the goal alone on the CPU,
the whole query is two launches (`FireRetriever._near_goal`).

`make_sampler(kind, scene, start, goal, checker, db_path, model_path)` serves `firewarp plan
--sampler fire|flame|static|mpnet|uniform`; the returned retrieval time (decomposition, projections,
embedding, query, GMM) is to be added to the planning time. Loading the database and model, embedding
the database and building the tree happen once per process (cached) and are reported as `setup_s`.
"""

from __future__ import annotations

import math
import threading
import time
from collections import OrderedDict
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from ..device import RecordedLaunch
from ..planning.samplers import SAMPLER_KINDS, Sampler, check_mixture
from ..scene import NearBlocksModel, PackedOccupancy, near_blocks_table
from .database import FireDatabase
from .primitives import LW_SIDE_VOXELS, ObjectCache, Projector, local_grids
from .results import Retrieval, RetrievalStats

LEAF_SIZE = 32  # database points per K-D tree leaf (at most kernels.latent.MAX_LEAF)
QUERY_LEAF_SIZE = 128  # query points per leaf of the traversal (a node of the query tree's leaves)
QUERY_GROUP_SIZE = 32  # query points per leaf of the query tree: one representative and its reach each
SCENES = 16  # workspaces whose code rows a retriever keeps (one per checker's occupancy grid)


def check_near(near: float | None) -> None:
    """FIRE's query grids lie within a positive distance of a target (None or inf: every grid)."""
    if near is not None and not near > 0:
        raise ValueError(f"query primitives come from grids within a positive distance, got near={near}")


@dataclass(frozen=True)
class RetrievalConfig:
    """What is retrieved (radius, unique) and the mixture made of it (sigma2, mix); the paper's values."""

    sigma2: float = 0.2  # GMM sigma^2 (FLAME's, as the paper)
    mix: float = 0.5  # lambda: probability of sampling the GMM
    wide: float = 0.0  # the share of mixture samples at twice sigma (firewarp's, for Experience.CONNECT; the paper: 0)
    radius: float | None = None  # R on squared latent distance; None: the model's (0.2 d_m)
    unique: bool = True  # one mixture component per distinct critical sample (as pyre)
    # FIRE: query primitives with x_target = the goal alone, not the start too (firewarp's, for
    # Experience.CONNECT, which uses only samples near the goal: half the embedding and the union)
    goal_only: bool = False
    # FIRE: a target's query primitives only from the local grids whose centre lies within `near` m of
    # one of its projection points (firewarp's, for Experience.CONNECT: the way out of the goal's region
    # is read from the obstacles there); None: every non-empty grid, the paper's
    near: float | None = None

    def __post_init__(self):
        check_mixture(self.sigma2, self.mix, self.wide)
        if self.radius is not None and not self.radius > 0:
            raise ValueError(f"the retrieval radius must be positive, got {self.radius}")
        check_near(self.near)
        if self.near == math.inf:  # (no limit: every grid)
            object.__setattr__(self, "near", None)

    @classmethod
    def with_mixture(cls, mix: float | None = None, sigma2: float | None = None,
                     goal_only: bool = False, near: float | None = None, wide: float = 0.0) -> "RetrievalConfig":
        """The paper's retrieval, with these GMM settings where given (and goal-side queries alone, from
        the grids near the target)."""
        return cls(goal_only=goal_only, near=near, wide=wide,
                   **{k: v for k, v in (("mix", mix), ("sigma2", sigma2)) if v is not None})


def row_width(latent: int) -> int:
    """Floats per latent row in the union kernel (the latent padded to a whole number of SIMD vectors)."""
    from ..kernels.latent import MAX_WIDTH

    for width in (8, 16, MAX_WIDTH):
        if latent <= width:
            return width
    raise ValueError(f"FIRE's latent search holds at most {MAX_WIDTH} latent dimensions; the model has {latent}")


def principal_axes(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(mean, orthonormal basis (d, d)) of the rows' principal axes, widest first: distances are
    unchanged in it, and the K-D trees' boxes follow the directions the points spread in."""
    d = z.shape[1]
    if len(z) < 2:
        return np.zeros(d, np.float32), np.eye(d, dtype=np.float32)
    mean = z.mean(0, dtype=np.float64)
    _, vectors = np.linalg.eigh(np.cov(z, rowvar=False, dtype=np.float64).reshape(d, d))
    return mean.astype(np.float32), np.ascontiguousarray(vectors[:, ::-1], np.float32)


class _EntryView:
    """How the union kernel maps hit primitives to entries and their sample rows (its launch, recorded)."""

    def __init__(self, wp, leaf, bit, sample, num_samples: int):
        self.leaf = wp.array(leaf, dtype=wp.int32, device="cpu")
        self.bit = wp.array(bit, dtype=wp.int32, device="cpu")
        self.sample = wp.array(np.asarray(sample, np.int32), dtype=wp.int32, device="cpu")
        self.marks = wp.zeros(max(num_samples, 1), dtype=wp.int8, device="cpu")
        self.rows = wp.zeros(max(num_samples, 1), dtype=wp.int32, device="cpu")
        self.entries = wp.zeros(max(len(leaf), 1), dtype=wp.int32, device="cpu")
        self.counts = wp.zeros(4, dtype=wp.int32, device="cpu")
        self.rows_host, self.entries_host = self.rows.numpy(), self.entries.numpy()
        self.counts_host = self.counts.numpy()
        self.launch, self.generation = None, -1


class LatentIndex:
    """The database primitives' latent rows in `kernels/latent.py`'s K-D tree, built once; the union
    of radius balls around query rows goes through `run` (kernel buffers) or `union` (arrays).

    Not thread-safe: callers take turns (`FireRetriever` holds a lock).
    """

    def __init__(self, z: np.ndarray):
        from ..device import init_warp
        from ..kernels import latent

        self.wp = wp = init_warp()
        self._kernels = latent
        z = np.asarray(z, np.float32)
        self.num_points, self.latent = z.shape
        self.width = row_width(self.latent)
        m, width = self.num_points, self.width
        rows = np.zeros((m, width), np.float32)
        rows[:, :self.latent] = z
        capacity = max(2 * m, 1)
        rows_wp = wp.array(rows.reshape(m, width), dtype=float, device="cpu")
        order = wp.empty(max(m, 1), dtype=wp.int32, device="cpu")
        self.info = wp.zeros((capacity, latent.TREE_INFO), dtype=wp.int32, device="cpu")
        self.lo = wp.zeros((capacity, width), dtype=float, device="cpu")
        self.hi = wp.zeros((capacity, width), dtype=float, device="cpu")
        count = wp.zeros(1, dtype=wp.int32, device="cpu")
        if m:
            wp.launch(latent.build_tree_kernel, dim=1,
                      inputs=[LEAF_SIZE, wp.empty((m, width), dtype=float, device="cpu"),
                              wp.empty(m, dtype=wp.int32, device="cpu")],
                      outputs=[rows_wp, order, self.info, self.lo, self.hi, count], device="cpu")
        self.count = int(count.numpy()[0])
        in_order = rows_wp.numpy()
        columns = np.zeros((width, m + 8), np.float32)  # padded: SIMD loads of the last block stay inside
        columns[:, :m] = in_order.T
        self.columns = wp.array(columns, dtype=float, device="cpu")
        # Primitive i sits at `position[i]` in leaf order: bit position - start of its leaf.
        position = np.empty(m, np.int64)
        position[order.numpy()[:m]] = np.arange(m)
        info = self.info.numpy()[:self.count]
        leaves = np.flatnonzero(info[:, 2] < 0)
        leaves = leaves[np.argsort(info[leaves, 0])]  # by position (breadth-first numbering is not)
        sizes = info[leaves, 1] - info[leaves, 0]
        leaf_at = np.repeat(leaves, sizes).astype(np.int32)
        bit_at = (np.arange(m) - np.repeat(info[leaves, 0], sizes)).astype(np.int32)
        if m and leaf_at.shape[0] != m:  # every point lies in exactly one leaf
            raise RuntimeError("latent K-D tree leaves do not cover the database")
        self._leaf_of, self._bit_of = leaf_at[position], bit_at[position]
        self.hitbits = wp.zeros(max(self.count, 1), dtype=wp.uint32, device="cpu")
        self.done = wp.zeros(max(self.count, 1), dtype=wp.int8, device="cpu")
        self.capacity, self.generation = 0, 0
        self._primitives = None

    def view(self, entry_primitive, entry_sample, num_samples: int) -> _EntryView:
        """The entries (their primitive's row in z and their sample row) that `run` reports."""
        entry_primitive = np.asarray(entry_primitive, np.int64)
        return _EntryView(self.wp, self._leaf_of[entry_primitive], self._bit_of[entry_primitive], entry_sample,
                          num_samples)

    def queries(self, n: int) -> np.ndarray:
        """The (capacity, width) host view of the query rows `run` reads, at least n rows (grown here;
        `generation` counts the growths, after which recorded launches on the buffer are stale)."""
        if n > self.capacity:
            wp = self.wp
            self.capacity = max(n, 2 * self.capacity, 64)
            c, width = self.capacity, self.width
            self.query = wp.zeros((c, width), dtype=float, device="cpu")
            self._q_tmp = wp.zeros((c, width), dtype=float, device="cpu")
            self._q_info = wp.zeros((2 * c, self._kernels.TREE_INFO), dtype=wp.int32, device="cpu")
            self._q_lo = wp.zeros((2 * c, width), dtype=float, device="cpu")
            self._q_hi = wp.zeros((2 * c, width), dtype=float, device="cpu")
            self._q_reach = wp.zeros(c, dtype=float, device="cpu")
            self._q_group = wp.zeros(c, dtype=wp.int32, device="cpu")
            self._stack = wp.zeros((3 * (2 * c + self.count) + 4, 2), dtype=wp.int32, device="cpu")
            self.query_host = self.query.numpy()
            self.generation += 1
        return self.query_host

    def run(self, view: _EntryView, n: int, r2: float) -> tuple[np.ndarray, int, np.ndarray]:
        """The union of the squared-radius-r2 balls around the first n query rows (which it reorders)
        -> (the view's distinct sample rows hit, ascending; entries hit; kernel counts)."""
        self.queries(n)
        if view.generation != self.generation:
            database, scratch = self.union_arrays(view)
            view.launch = RecordedLaunch(self.wp.launch(
                self._kernels.union_kernel, dim=1, inputs=[*database, 0, QUERY_LEAF_SIZE, QUERY_GROUP_SIZE, 0.0, *scratch],
                outputs=[self.query, view.rows, view.entries, view.counts], device="cpu", record_cmd=True))
            view.generation = self.generation
        view.launch.set(num_queries=int(n), r2=float(r2))
        view.launch.launch()
        counts = view.counts_host.copy()
        return view.rows_host[:counts[0]].copy(), int(counts[1]), counts

    def union_arrays(self, view: _EntryView) -> tuple[list, list]:
        """`kernels.latent.radius_union`'s database arguments (the tree, the view's entries) and scratch (the
        query buffers as of `generation`), in its order; its outputs are `query` and the view's rows, entries
        and counts."""
        return ([self.info, self.lo, self.hi, self.count, self.columns, view.leaf, view.bit, view.sample],
                [self._q_tmp, self._q_info, self._q_lo, self._q_hi, self._q_reach, self._q_group, self._stack,
                 self.hitbits, self.done, view.marks])

    def union(self, zq, r: float) -> np.ndarray:
        """Sorted rows of z within distance r of any row of zq (n, latent)."""
        zq = np.asarray(zq, np.float32).reshape(-1, self.latent)
        if len(zq) == 0 or self.num_points == 0:
            return np.zeros(0, np.int64)
        if self._primitives is None:
            self._primitives = self.view(np.arange(self.num_points), np.arange(self.num_points), self.num_points)
        rows = self.queries(len(zq))
        rows[:len(zq)] = 0.0
        rows[:len(zq), :self.latent] = zq
        return self.run(self._primitives, len(zq), float(r) ** 2)[0].astype(np.int64)


class _GoalBlocks:
    """`kernels.primitives.goal_blocks_kernel`'s recorded launch for one robot's projections and one grid: the
    goal's projection points and the blocks near them (`FireRetriever._near_goal`). `capacity`: primitive rows."""

    def __init__(self, wp, projector: Projector, grid, target, capacity: int, near: float):
        from ..kernels import primitives, voxelize

        robot_arrays, links, num_links = projector.arrays
        self.model = model = NearBlocksModel(grid)
        points = projector.num_projections
        io = {"prim": wp.zeros((capacity, voxelize.PRIM_COLUMNS), dtype=wp.float64, device="cpu"),
              "point": wp.zeros(points, dtype=wp.vec3, device="cpu"),
              "flat": wp.zeros((1, 3 * points), dtype=float, device="cpu"),
              "key": wp.zeros((model.blocks, 3), dtype=wp.int64, device="cpu"),
              "code": wp.zeros(model.blocks, dtype=wp.uint64, device="cpu"),
              "count": wp.zeros(1, dtype=wp.int32, device="cpu")}
        pose = wp.zeros((1, num_links), dtype=wp.transform, device="cpu")
        launch = wp.launch(primitives.goal_blocks_kernel, dim=1,
                           inputs=[robot_arrays, links, model.grid, target, 0, io["prim"], wp.float64(near),
                                   model.occupied, pose, *model.scratch],
                           outputs=[io["point"], io["flat"], io["key"], io["code"], io["count"]], device="cpu",
                           record_cmd=True)
        self.run, self.capacity, self.io = RecordedLaunch(launch, io, capacity), capacity, io
        self.side = LW_SIDE_VOXELS * grid.size  # the local grids' side (m)
        self.table = None  # the primitive table in `io["prim"]`
        self.retrieve: RecordedLaunch | None = None  # `kernels.latent.near_retrieve_kernel`'s, over these outputs
        self.recorded_with = None  # the index generation `retrieve` was recorded with


@dataclass
class _Workspace:
    """What a retriever keeps of one workspace: its local grids' rows of the encoder's code table and centres."""

    num_grids: int
    grid_row: np.ndarray  # (G padded to 8,) int32: rows of `InferenceEncoder.code_table`
    grid_center: np.ndarray  # (3, G padded to 8) float32
    generation: int  # the code table's generation the rows belong to


class FireRetriever:
    """A database embedded by a trained encoder (the paper's offline step); queries by K-D trees."""

    def __init__(self, db: FireDatabase, model, radius: float, config: RetrievalConfig = RetrievalConfig()):
        from ..device import init_warp
        from ..kernels.latent import MAX_PROJECTIONS, MAX_UNITS
        from .encoder import InferenceEncoder

        self.db, self.model, self.config = db, model, config
        self.radius = float(radius)
        self.encoder = enc = InferenceEncoder(model)
        widths = [enc.units] + [w.shape[1] for w, _ in enc.layers]
        if max(widths) > MAX_UNITS or len(enc.proj_w) > MAX_PROJECTIONS:
            raise ValueError(f"FIRE's query embedding holds layers of at most {MAX_UNITS} units and "
                             f"{MAX_PROJECTIONS} projections; the model has {widths} and {len(enc.proj_w)}")
        # Entries of one local grid and problem share their primitive (the projection index and the
        # sample are not part of it): embed and index each distinct primitive once. Mining-only path
        # samples' entries are left out: retrieval returns critical samples.
        usable = db.retrieval_entries
        features = np.ascontiguousarray(db.entry_features(usable))
        rows = features.view(np.dtype((np.void, features.dtype.itemsize * features.shape[1]))).ravel()
        _, first, inverse = np.unique(rows, return_index=True, return_inverse=True)
        self.primitive_of_entry = inverse.ravel()
        z = enc.embed(features[first])  # (its codes' occupancy part stays cached: a query meets many of them again)
        self.basis_mean, self.basis = principal_axes(z)
        self.z = np.ascontiguousarray((z - self.basis_mean) @ self.basis, np.float32)  # the index's rows
        # The samples those entries name, apart (rows of `samples`): the union kernel marks and lists them.
        used, entry_sample = np.unique(db.entry_sample[usable], return_inverse=True)
        self.samples = db.samples[used]
        self.entry_sample = entry_sample.ravel().astype(np.int64)
        self.index = LatentIndex(self.z)
        self._entries = self.index.view(self.primitive_of_entry, self.entry_sample, len(self.samples))
        self.wp = wp = init_warp()
        flat, dims = [], []
        for w, b in enc.layers:
            offset = sum(len(x) for x in flat)
            dims.append((w.shape[0], w.shape[1], offset, offset + w.size))
            flat += [w.ravel(), b]
        self._model = [wp.array(np.concatenate([enc.centre_w, enc.proj_w]), dtype=float, device="cpu"),
                       wp.array(enc.target_w, dtype=float, device="cpu"),  # (x_target's part: in the kernel)
                       wp.array(enc.first_b, dtype=float, device="cpu"),
                       wp.array(np.concatenate(flat) if flat else np.zeros(1, np.float32), dtype=float, device="cpu"),
                       wp.array(np.asarray(dims, np.int32).reshape(-1, 4), dtype=wp.int32, device="cpu"),
                       int(enc.output_relu), wp.array(self.basis_mean, dtype=float, device="cpu"),
                       wp.array(self.basis, dtype=float, device="cpu")]
        # per number of targets (2: start and goal; 1: the goal alone): the embedding's target rows and launch
        self._targets = {}
        for count in (1, 2):
            target = wp.zeros((count, db.dof), dtype=float, device="cpu")
            points = wp.zeros((count, 3 * len(enc.proj_w)), dtype=float, device="cpu")
            self._targets[count] = {"target": target, "points": points, "target_host": target.numpy(),
                                    "points_host": points.numpy(), "launch": None, "generation": -1}
        self._workspaces = ObjectCache(SCENES)
        self._grids = None  # the embedding's staging of a workspace's grid rows and centres (`embed_queries`)
        self._near2 = -1.0 if config.near is None else float(config.near) ** 2
        self._near_run: RecordedLaunch | None = None  # `_near_workspace`'s grid selection
        self._fused: RecordedLaunch | None = None  # `_near_embed`'s launch
        self._fused_generation = -1  # the index's query buffers it was recorded with
        self._goal_blocks: dict = {}  # (id of a projector, grid key) -> (the projector, its `_GoalBlocks`)
        self._steps_only = False  # `prepare`: a goal query by its steps (their launches recorded too)
        self._encoder_struct = None  # (the occupancy branch's first array, `_encoder_arrays`' struct)
        self._count = wp.zeros(1, dtype=wp.int32, device="cpu")  # the embedding's query rows
        self._count_host = self._count.numpy()
        self._projectors = ObjectCache(4)  # robots
        self._last_projector = (None, None, None)  # (robot, device, its projector): `projector`'s last answer
        self._lock = threading.RLock()  # (re-entrant: `retrieve` takes `workspace`)
        self._warmed: set = set()  # (robot, device) pairs `prepare` has run a warm-up retrieval for

    @classmethod
    def from_files(cls, db_path, model_path, config: RetrievalConfig = RetrievalConfig()) -> "FireRetriever":
        from .encoder import load_model

        db = FireDatabase.load(db_path)
        model, payload = load_model(model_path)
        radius = config.radius if config.radius is not None else float(payload.get("radius", 0.1))
        if model.config.dof != db.dof or model.config.num_projections != db.num_projections:
            raise ValueError(f"model {model_path} expects {model.config.dof} joints and "
                             f"{model.config.num_projections} projections; database {db_path} has "
                             f"{db.dof} and {db.num_projections}")
        return cls(db, model, radius, config)

    def radius_union(self, zq: np.ndarray, r: float) -> np.ndarray:
        """Sorted rows of `self.z` (distinct database primitives, in the index's basis) within distance r
        of any query row."""
        return self.index.union(zq, r)

    def prepare(self, checker) -> None:
        """Set up what a retrieval with this checker's robot needs, untimed: its projections' upload and, once
        per robot and device, one retrieval in a scene of its own (a box by the hand), which records the
        launches and sizes the buffers the first timed query would otherwise (~6 ms in it)."""
        with self._lock:
            self.projector(checker)
            key = (id(checker.robot), str(checker.device))
            if key not in self._warmed:
                from ..collision import Checker
                from ..scene import Primitive, Scene

                robot = checker.robot
                q = (np.asarray(robot.lower) + np.asarray(robot.upper)) / 2
                hand = self.projector(checker)(q)[0, -1]  # the last projection point (the hand's, last in the chain)
                box = Primitive("warm-up", "box", (0.2, 0.2, 0.2), hand + np.array([0.15, 0.0, 0.0]))  # grids near it
                self.index.queries(WARM_QUERY_ROWS)  # (room a query would otherwise grow, re-recording launches)
                warm = Checker(robot, Scene([box]), device=checker.device)
                self.retrieve(warm, q, q)
                self._steps_only = True  # (and the steps, which run where the two launches decline)
                try:
                    self.retrieve(warm, q, q)
                finally:
                    self._steps_only = False
                if self.config.near is not None:  # (the host's voxeliser, where `near_points` declines)
                    PackedOccupancy.from_scene(warm.scene, warm.grid, blocks=((0, 0, 0), (1, 1, 1)))
                self._warmed.add(key)

    def projector(self, checker) -> Projector:
        """The projections for the checker's robot on its device (one per robot and device, kept)."""
        last = self._last_projector
        if last[0] is checker.robot and last[1] == checker.device:  # (the common case: plain attribute reads)
            return last[2]
        per_device = self._projectors.get(checker.robot, lambda robot: {})
        if checker.device not in per_device:
            per_device[checker.device] = Projector.for_robot(checker.robot, checker.device)
        self._last_projector = (checker.robot, checker.device, per_device[checker.device])
        return per_device[checker.device]

    def _workspace(self, occupancy) -> _Workspace:
        grids = local_grids(occupancy)
        g = len(grids)
        padded = max(-(-g // 8) * 8, 8)
        rows = np.zeros(padded, np.int32)
        centre = np.zeros((3, padded), np.float32)
        generation = self.encoder.generation
        if g:
            rows[:g], generation = self.encoder.code_rows(grids.codes)
            rows[g:] = rows[0]
            centre[:, :g] = grids.centers.T
        return _Workspace(g, rows, centre, generation)

    def workspace(self, occupancy) -> _Workspace:
        """The workspace's local grids and their rows of the encoder's code table (made on first use,
        kept; made again if the code table restarted)."""
        with self._lock:
            workspace = self._workspaces.get(occupancy, self._workspace)
            if workspace.num_grids and workspace.generation != self.encoder.generation:
                workspace = self._workspace(occupancy)
                self._workspaces.put(occupancy, workspace)
            return workspace

    def _near_occupancy(self, checker, p: np.ndarray):
        """The occupancy a near query selects from, for projection points p (N, 3): the checker's whole
        workspace if built, else voxelised in the lattice blocks around the points alone (each block as the
        whole workspace's)."""
        occupancy = checker.packed_occupancy_if_built
        if occupancy is None:  # one launch where the voxeliser needs no host test (every MBM scene)
            occupancy = PackedOccupancy.near_points(checker.scene, checker.grid, p, float(self.config.near))
        if occupancy is None:  # the blocks whose centre may lie within `near` of a point (plain floats: 6 numbers)
            near, side = float(self.config.near), LW_SIDE_VOXELS * checker.grid.size
            low, high = p.min(0).tolist(), p.max(0).tolist()
            blocks = ([math.ceil((v - near) / side - 0.5) for v in low],
                      [math.floor((v + near) / side - 0.5) + 1 for v in high])
            occupancy = PackedOccupancy.from_scene(checker.scene, checker.grid, blocks=blocks)
        return occupancy

    def _near_select2(self) -> float:
        """The squared reach of the near selection (the margin: the embedding decides in float32, in its own
        order, which grids give a target primitives)."""
        near = float(self.config.near)
        return near * near * (1 + 1e-5) + 1e-9

    def _near_workspace(self, occupancy, p: np.ndarray) -> _Workspace:
        """The local grids of `occupancy` within `config.near` of projection points p (N, 3) with their code
        rows (codes of those grids only). Not kept: the grids depend on the targets (a superset of what the
        embedding keeps, which decides exactly)."""
        g = len(occupancy.codes)
        near_run = self._near_run
        if near_run is None or near_run.capacity < max(g, len(p)):
            near_run = self._near_run = self._near_launch(max(g, len(p), 2 * (near_run.capacity if near_run else 512)))
        near_run.views["key"][:g] = occupancy.keys
        near_run.views["code"][:g] = occupancy.codes
        near_run.views["point"][:len(p)] = p
        near_run.set(num_grids=g, side=LW_SIDE_VOXELS * occupancy.grid.size, num_points=len(p),
                     near2=self._near_select2())
        near_run.launch()
        kept = int(near_run.views["count"][0])
        padded = max(-(-kept // 8) * 8, 8)
        rows = np.zeros(padded, np.int32)
        generation = self.encoder.generation
        if kept:
            rows[:kept], generation = self.encoder.code_rows(near_run.views["kept_code"][:kept])
            rows[kept:] = rows[0]
        return _Workspace(kept, rows, near_run.views["center"][:, :padded], generation)

    def _near_embed(self, occupancy, targets: np.ndarray, p: np.ndarray) -> int | None:
        """`_near_workspace` and `embed_queries` in one launch (`kernels.latent.near_embed_kernel`: the
        Python between three launches cost more than their kernels), for targets (T, D) and their projection
        points p (T x P, 3) float32 -> query rows written; None where the encoder's code table could pass its
        limit (the caller takes the two steps, which can start it afresh)."""
        g = len(occupancy.codes)
        if g == 0:
            return 0
        enc, slot = self.encoder, self._targets[len(targets)]
        with enc.codes_lock:
            kept = enc.kept_codes(g)
            if kept is None:
                return None
            (conv_w, conv_b, code_w), keys, key_rows, filled, table, limit = kept
            slot["target_host"][:] = targets  # (the kernel takes the first layer's part from them)
            slot["points_host"][:] = p.reshape(len(targets), -1)
            self.index.queries(len(targets) * g)
            run = self._fused
            if run is None or run.capacity < max(g, len(p)) or self._fused_generation != self.index.generation:
                capacity = max(g, len(p), 2 * (run.capacity if run else 512))
                run = self._fused = self._fused_launch(capacity, (conv_w, conv_b, code_w), keys, key_rows, filled)
                self._fused_generation = self.index.generation
            run.views["key"][:g] = occupancy.keys
            run.views["code"][:g] = occupancy.codes
            run.views["point"][:len(p)] = p
            run.set(num_grids=g, side=LW_SIDE_VOXELS * occupancy.grid.size, num_points=len(p),
                    select2=self._near_select2(), code_limit=limit, target_in=slot["target"],
                    target_points=slot["points"], table_inout=table)  # (the table is replaced when it grows)
            run.launch()
            n = int(run.views["count"][0])
        return None if n < 0 else n

    def _near_goal(self, checker, goal: np.ndarray) -> tuple[np.ndarray, int, int, float] | None:
        """A near query of the goal alone in two launches (`_GoalBlocks`, then `kernels.latent.near_retrieve_kernel`:
        the Python between the steps' four launches cost as much as their kernels) -> (the sample rows hit, the
        entries hit, the query rows, the occupancy's seconds: the goal's projections and the blocks near them);
        None where the steps run instead (a checker off the CPU or that built its workspace, a scene whose voxels the
        host must test, a code table that could pass its limit: the steps can start it afresh)."""
        table = near_blocks_table(checker.scene)
        if str(checker.device) != "cpu" or checker.packed_occupancy_if_built is not None or table is None:
            return None
        t0 = time.perf_counter()
        projector, slot = self.projector(checker), self._targets[1]
        key = (id(projector), checker.grid.key)
        kept = self._goal_blocks.get(key)
        if kept is None or kept[0] is not projector or kept[1].capacity < len(table.voxel_rows):
            capacity = max(len(table.voxel_rows), 2 * kept[1].capacity if kept else 64)
            kept = self._goal_blocks[key] = (projector, _GoalBlocks(self.wp, projector, checker.grid, slot["target"],
                                                                    capacity, self.config.near))
        blocks = kept[1]
        slot["target_host"][0] = goal
        run = blocks.run
        if blocks.table is not table:  # (a robot at one shelf plans many queries there)
            run.views["prim"][:len(table.voxel_rows)] = table.voxel_rows
            run.set(num_prims=len(table.voxel_rows))
            blocks.table = table
        run.launch()
        g = run.item("count")
        occupancy_s = time.perf_counter() - t0
        if g < 0:
            return None
        enc = self.encoder
        with enc.codes_lock:
            codes = enc.kept_codes(g)
            if codes is None:
                return None
            self.index.queries(g)
            if blocks.recorded_with != self.index.generation:  # (its query buffers grew)
                blocks.retrieve = self._near_retrieve_launch(blocks, codes)
                blocks.recorded_with = self.index.generation
            launch = blocks.retrieve
            launch.set(code_limit=codes[-1], table_inout=codes[-2])  # (the table is replaced when it grows)
            launch.launch()
        n = launch.item("embed_count")
        if n < 0:
            return None
        counts = self._entries.counts_host
        return self._entries.rows_host[:counts[0]].copy(), int(counts[1]), n, occupancy_s

    def _near_retrieve_launch(self, blocks: _GoalBlocks, codes) -> RecordedLaunch:
        """`kernels.latent.near_retrieve_kernel`'s recorded launch over `blocks`' outputs (room for every block
        of its grid) and the index's query buffers as of now."""
        from ..kernels import latent

        wp, (occupancy_branch, keys, key_rows, filled, table, limit) = self.wp, codes
        database, union_scratch = self.index.union_arrays(self._entries)
        io, view = {"embed_count": wp.zeros(2, dtype=wp.int32, device="cpu")}, self._entries
        launch = wp.launch(latent.near_retrieve_kernel, dim=1,
                           inputs=[self._encoder_arrays(occupancy_branch), *database, blocks.io["key"], blocks.io["code"],
                                   blocks.io["count"], wp.float64(blocks.side), blocks.io["point"], self._near_select2(), limit,
                                   self._targets[1]["target"], blocks.io["flat"], self._near2, QUERY_LEAF_SIZE,
                                   QUERY_GROUP_SIZE, self.radius, keys, key_rows, filled, table,
                                   *self._embed_scratch(blocks.model.blocks), *union_scratch],
                           outputs=[self.index.query, io["embed_count"], view.rows, view.entries, view.counts],
                           device="cpu", record_cmd=True)
        return RecordedLaunch(launch, io)

    def _encoder_arrays(self, occupancy_branch):
        """The encoder as `kernels.types.EncoderArrays` (the occupancy branch's arrays from the encoder, made once;
        the layers and basis: `_model`)."""
        from ..kernels import types

        kept = self._encoder_struct
        if kept is None or kept[0] is not occupancy_branch[0]:
            arrays = types.EncoderArrays()
            (arrays.conv_w, arrays.conv_b, arrays.code_w, arrays.first_w, arrays.target_w, arrays.first_b,
             arrays.layer_w, arrays.layer_dims, arrays.output_relu, arrays.basis_mean, arrays.basis) = (
                *occupancy_branch, *self._model)
            kept = self._encoder_struct = (occupancy_branch[0], arrays)
        return kept[1]

    def _embed_scratch(self, grids: int) -> list:
        """`kernels.latent.near_embed`'s scratch for up to `grids` grids (kept codes, rows, centres, kept grids;
        padded by a SIMD block)."""
        wp, rows = self.wp, grids + 8
        return [wp.zeros(rows, dtype=wp.uint64, device="cpu"), wp.zeros(rows, dtype=wp.int32, device="cpu"),
                wp.zeros((3, rows), dtype=float, device="cpu"), wp.zeros(rows, dtype=wp.int32, device="cpu")]

    def _fused_launch(self, capacity: int, occupancy_branch, keys, key_rows, filled) -> RecordedLaunch:
        """`kernels.latent.near_embed_kernel`'s recorded launch with room for `capacity` grids and points."""
        from ..kernels import latent

        wp = self.wp
        io = {"key": wp.zeros((capacity, 3), dtype=wp.int64, device="cpu"),
              "code": wp.zeros(capacity, dtype=wp.uint64, device="cpu"),
              "point": wp.zeros(capacity, dtype=wp.vec3, device="cpu"),
              "count": wp.zeros(2, dtype=wp.int32, device="cpu")}
        slot = self._targets[1]
        launch = wp.launch(latent.near_embed_kernel, dim=1,
                           inputs=[self._encoder_arrays(occupancy_branch), io["key"], io["code"], 0, 0.0, io["point"], 0,
                                   0.0, 0, slot["target"], slot["points"], self._near2, keys, key_rows, filled,
                                   self.encoder.code_table, *self._embed_scratch(capacity)],
                           outputs=[self.index.query, io["count"]], device="cpu", record_cmd=True)
        return RecordedLaunch(launch, io, capacity)

    def _near_launch(self, capacity: int) -> RecordedLaunch:
        """`kernels.primitives.near_grids_kernel`'s recorded launch with room for `capacity` grids and points."""
        from ..kernels import primitives

        wp = self.wp
        io = {"key": wp.zeros((capacity, 3), dtype=wp.int64, device="cpu"),
              "code": wp.zeros(capacity, dtype=wp.uint64, device="cpu"),
              "point": wp.zeros(capacity, dtype=wp.vec3, device="cpu"),
              "center": wp.zeros((3, capacity + 8), dtype=float, device="cpu"),  # (+8: a padded SIMD block)
              "kept_code": wp.zeros(capacity, dtype=wp.uint64, device="cpu"),
              "count": wp.zeros(1, dtype=wp.int32, device="cpu")}
        launch = wp.launch(primitives.near_grids_kernel, dim=1,
                           inputs=[io["key"], io["code"], 0, 0.0, io["point"], 0, 0.0],
                           outputs=[io["center"], io["kept_code"], io["count"]], device="cpu", record_cmd=True)
        return RecordedLaunch(launch, io, capacity)

    def embed_queries(self, workspace: _Workspace, targets: np.ndarray, points: np.ndarray) -> int:
        """The workspace's primitives of targets (T, D), T = 1 or 2 (their projection points (T, P, 3)),
        embedded into the index's query rows, target after target: every grid's, or with `config.near`
        those of the grids near the target -> rows written."""
        slot = self._targets[len(targets)]
        slot["target_host"][:] = targets
        slot["points_host"][:] = np.asarray(points, np.float32).reshape(len(targets), -1)
        self.index.queries(len(targets) * workspace.num_grids)
        padded = len(workspace.grid_row)
        if self._grids is None or self._grids[2].shape[0] < padded:  # the grids' staging, grown to fit
            wp = self.wp
            capacity = max(padded, 2048, 2 * (self._grids[2].shape[0] if self._grids else 0))
            row, center = wp.zeros(capacity, dtype=wp.int32, device="cpu"), wp.zeros((3, capacity), dtype=float,
                                                                                     device="cpu")
            self._grids = (row, center, row.numpy(), center.numpy(), wp.zeros(capacity, dtype=wp.int32, device="cpu"))
        row, center, row_host, center_host, kept = self._grids
        row_host[:padded] = workspace.grid_row
        center_host[:, :padded] = workspace.grid_center
        if slot["launch"] is None or slot["generation"] != self.index.generation:
            from ..kernels import latent

            slot["launch"] = RecordedLaunch(self.wp.launch(
                latent.embed_kernel, dim=1, inputs=[*self._model, self.encoder.code_table, row, center, 0,
                                                    slot["target"], slot["points"], self._near2, kept],
                outputs=[self.index.query, self._count], device="cpu", record_cmd=True))
            slot["generation"] = self.index.generation
        launch = slot["launch"]
        launch.set(code_table=self.encoder.code_table,  # (replaced when it grows)
                   grid_row=row, grid_center=center, kept_scratch=kept, num_grids=workspace.num_grids)
        launch.launch()
        return int(self._count_host[0])

    def retrieve(self, checker, start, goal) -> tuple[np.ndarray, RetrievalStats]:
        """-> (critical samples (K, D), stats); with `config.goal_only` the goal's query primitives alone,
        with `config.near` those of the grids near the target."""
        dof = self.db.dof
        if not np.size(start) == np.size(goal) == dof:
            raise ValueError(f"start and goal must hold {dof} joint values each, got {np.size(start)} and "
                             f"{np.size(goal)}")
        targets = np.empty((1 if self.config.goal_only else 2, dof))
        targets[-1] = np.ravel(goal)
        if not self.config.goal_only:
            targets[0] = np.ravel(start)
        occupancy_s = 0.0
        with self._lock:
            t0 = time.perf_counter()
            goal_query = self.config.near is not None and len(targets) == 1 and not self._steps_only
            fused = self._near_goal(checker, targets[-1]) if goal_query else None
            if fused is not None:  # (two launches: the projections in the occupancy's, the embedding in the query's)
                rows, entries, n, occupancy_s = fused
                t1 = t2 = t0 + occupancy_s
            elif self.config.near is None:
                workspace = self.workspace(checker.packed_occupancy)
                points = self.projector(checker)(targets) if workspace.num_grids else None
                t1 = time.perf_counter()
                n = self.embed_queries(workspace, targets, points) if workspace.num_grids else 0
            else:
                points = self.projector(checker)(targets)
                p = np.asarray(points, np.float32).reshape(-1, 3)
                t_near = time.perf_counter()
                occupancy = self._near_occupancy(checker, p)
                occupancy_s = time.perf_counter() - t_near
                t1 = time.perf_counter()
                n = self._near_embed(occupancy, targets, p)
                if n is None:  # (the code table could pass its limit: the two steps, which can start it afresh)
                    workspace = self._near_workspace(occupancy, p)
                    n = self.embed_queries(workspace, targets, points) if workspace.num_grids else 0
            if fused is None:
                t2 = time.perf_counter()
                rows, entries = (self.index.run(self._entries, n, self.radius)[:2] if n
                                 else (np.zeros(0, np.int32), 0))
            if not self.config.unique:
                hit = self._entries.entries_host[:entries]
                rows = self.entry_sample[hit]
            t3 = time.perf_counter()
        stats = RetrievalStats(query_primitives=n, retrieved_entries=int(entries), gmm_components=int(len(rows)),
                               primitives_s=t1 - t0 - occupancy_s, embed_s=t2 - t1, query_s=t3 - t2,
                               occupancy_s=occupancy_s)
        return np.take(self.samples, rows, axis=0), stats  # (a third of fancy indexing's time)


# Query rows the warm-up reserves: MBM workspaces give 30-110 near the goal, up to ~3,300 from every grid.
WARM_QUERY_ROWS = 4096
CACHE_SIZE = 16  # retrievers kept per process: every sampler of an experiment stays loaded
_CACHE: OrderedDict = OrderedDict()
_CACHE_LOCK = threading.Lock()  # the retrieval worker (ConcurrentRetrieval) and the caller share it


def _cached(kind: str, db_path, model_path, config: RetrievalConfig):
    """One retriever per (kind, files, modification times, radius, unique, FIRE's goal_only and near) and
    process, the least recently used dropped beyond CACHE_SIZE: the mixture's sigma2 and lambda are
    applied to what it retrieves, so samplers that differ only there share it. -> (retriever, seconds
    spent loading)."""
    from .baselines import FlameRetriever, StaticRetriever

    if kind == "fire" and model_path is None:
        raise ValueError("--sampler fire needs --model (a model trained by 'firewarp train')")
    if kind == "mpnet":  # a network, no database (what is given as one is not read)
        if model_path is None:
            raise ValueError("--sampler mpnet needs --model (a model trained by 'firewarp train-mpnet')")
        db_path = None
    for what, path in (("database", db_path), ("model", model_path)):
        if path is not None and not Path(path).is_file():
            raise FileNotFoundError(f"experience {what} {path} does not exist")
    with _CACHE_LOCK:
        paths = [Path(p).resolve() for p in (db_path, model_path) if p is not None]
        key = (kind, tuple((str(p), p.stat().st_mtime_ns) for p in paths), config.radius, config.unique,
               config.goal_only and kind == "fire", config.near if kind == "fire" else None)
        hit = _CACHE.get(key)
        if hit is not None:
            _CACHE.move_to_end(key)
            return hit, 0.0
        t0 = time.perf_counter()
        if kind == "fire":
            retriever = FireRetriever.from_files(db_path, model_path, config)
        elif kind == "mpnet":
            from .mpnet import MpnetRetriever

            retriever = MpnetRetriever.from_file(model_path)
        elif kind == "flame":
            retriever = FlameRetriever.from_file(db_path, config)  # (refuses a database of FIRE's Alg. 1)
        else:
            retriever = StaticRetriever(FireDatabase.load(db_path), config)
        _CACHE[key] = retriever
        while len(_CACHE) > CACHE_SIZE:
            _CACHE.popitem(last=False)
        return retriever, time.perf_counter() - t0


def preload(kind: str, db_path, model_path=None, config: RetrievalConfig = RetrievalConfig()) -> float:
    """Load (and for FIRE embed and index) a database ahead of the timed queries, as the paper's
    offline step; later `make_sampler` calls with the same files reuse it. -> seconds spent."""
    if kind not in SAMPLER_KINDS or kind == "uniform":
        raise ValueError(f"nothing to load for sampler {kind!r}")
    return _cached(kind, db_path, model_path, config)[1]


def make_sampler(kind: str, problem_scene, start, goal, checker, db_path=None, model_path=None,
                 config: RetrievalConfig = RetrievalConfig()) -> Retrieval:
    """The planner's sampler for one problem and what retrieving it cost.

    kind: "fire" (needs db_path and model_path), "flame" and "static" (db_path), "mpnet" (model_path:
    MPNet's predicted path, `fire.mpnet`), "uniform".
    `checker` is the problem's `Checker` (its occupancy grid and FK kernels are used); pass None to
    have one built from `problem_scene`. `time_s` covers the retrieval proper: projections,
    embedding, the latent radius union and the GMM. The occupancy grid is the problem's sensed
    workspace (the paper's octomap, an input); building it in local grids from primitives when the
    checker has not yet done so, with FIRE's occupancy part of each grid, is reported apart as
    `occupancy_s` (`plan_query` adds it to the query's time);
    `setup_s` is the one-off load/embed/tree time of the first call in a process.
    """
    checker, retriever, prepared = _prepare(kind, problem_scene, checker, db_path, model_path, config)
    if retriever is None:
        return Retrieval(Sampler.uniform(checker.robot.dof), 0.0, RetrievalStats())
    return _retrieve(kind, retriever, checker, start, goal, config, prepared)


def _prepare(kind: str, problem_scene, checker, db_path, model_path, config: RetrievalConfig,
             workspace: bool = True):
    """Everything before the timed retrieval: the settings checked, the retriever (loaded once per
    process), the sensed workspace (unless not `workspace`: then the retrieval builds it) and FIRE's
    kernels (loaded here, never first on the retrieval worker).
    -> (checker, retriever or None for uniform, (setup_s, occupancy_s))."""
    if kind not in SAMPLER_KINDS:
        raise ValueError(f"unknown sampler {kind!r}; choose from {', '.join(SAMPLER_KINDS)}")
    if checker is None:
        from ..collision import Checker
        from ..robot import RobotModel

        checker = Checker(RobotModel.fetch(), problem_scene)
    if kind == "uniform":
        return checker, None, (0.0, 0.0)
    if db_path is None and kind != "mpnet":
        raise ValueError(f"--sampler {kind} needs --db (a database written by 'firewarp mine')")
    retriever, setup_s = _cached(kind, db_path, model_path, config)
    from ..device import init_warp
    from ..kernels import voxelize

    wp = init_warp()
    wp.load_module(voxelize, device="cpu")  # the voxeliser's kernels: loaded, not timed
    if kind == "fire":
        from ..kernels import latent, primitives

        wp.load_module(primitives, device=checker.device)
        wp.load_module(latent, device="cpu")
        retriever.prepare(checker)
    t_occ = _workspace_time(kind, retriever, checker) if workspace else 0.0
    return checker, retriever, (setup_s, t_occ)


def _workspace_time(kind: str, retriever, checker) -> float:
    """Build what the retrieval reads of the problem's workspace alone -> seconds: the sensed workspace W
    in local grids (an input, as the paper's octomap) and, for FIRE, the encoder's occupancy part of
    each grid (kept per workspace: a robot at one shelf plans many queries there). STATIC reads none."""
    t0 = time.perf_counter()
    if kind == "fire" and retriever.config.near is not None:
        return 0.0  # the retrieval voxelises and codes the grids near its targets (`FireRetriever._near_workspace`)
    if kind != "static":
        checker.packed_occupancy
        if kind == "fire":
            retriever.workspace(checker.packed_occupancy)
    return time.perf_counter() - t0


def _retrieve(kind: str, retriever, checker, start, goal, config: RetrievalConfig,
              prepared: tuple[float, float]) -> Retrieval:
    """The timed retrieval proper -> make_sampler's Retrieval."""
    t0 = time.perf_counter()
    fixed = getattr(retriever, "fixed_sampler", None)  # STATIC: the same mixture for every query, made once
    if fixed is not None:
        sampler, stats = fixed(config.sigma2, config.mix, kind, config.wide)
        return Retrieval(sampler, time.perf_counter() - t0, stats, *prepared)
    centers, stats = retriever.retrieve(checker, start, goal)
    if len(centers):
        sampler = Sampler.gmm(centers, sigma2=config.sigma2, mix=config.mix, name=kind, wide=config.wide)
    else:
        sampler = Sampler.uniform(checker.robot.dof)  # nothing retrieved: uniform (as FLAME)
    setup_s, occupancy_s = prepared
    return Retrieval(sampler, time.perf_counter() - t0 - stats.occupancy_s, stats, setup_s,
                     occupancy_s + stats.occupancy_s)


_WORKER: list[ThreadPoolExecutor] = []
_WORKER_LOCK = threading.Lock()


def _worker() -> ThreadPoolExecutor:
    """The process's retrieval thread (one: concurrent queries would compete for the same cores)."""
    with _WORKER_LOCK:
        if not _WORKER:
            _WORKER.append(ThreadPoolExecutor(max_workers=1, thread_name_prefix="firewarp-retrieval"))
        return _WORKER[0]


class ConcurrentRetrieval:
    """`make_sampler` on a worker thread, for a planner that starts with uniform samples and takes
    the retrieved sampler between two kernel chunks (`KernelPlanner.solve(pending_sampler=...)`).

    Not the paper's protocol (there retrieval precedes planning): retrieval then costs the query
    only the switch, and an easy query may be solved before the experiences arrive. The worker
    releases the GIL in numpy and its kernel launches, and the planner's launches release it too, so
    the two use two cores. Two Warp CPU kernels may then run at once (the worker's projections,
    embedding and union beside the planner's chunk): Warp 1.19 passes each its task index as an
    argument, and the retrieval's kernels write only the retriever's own buffers (tests/test_cuda.py
    runs the same on CUDA). The caller waits (`wait()`) after the solve,
    outside its timing.
    """

    def __init__(self, kind: str, problem_scene, start, goal, checker, db_path=None, model_path=None,
                 config: RetrievalConfig = RetrievalConfig()):
        if kind == "uniform":
            raise ValueError(f"sampler {kind!r} retrieves nothing: plan with uniform sampling directly")
        # Before the clock starts, on this thread (`_prepare`): bad settings or files fail here, and
        # the first query of a process loads the database here (`setup_s`, not retrieval time).
        checker, retriever, prepared = _prepare(kind, problem_scene, checker, db_path, model_path, config)
        self.occupancy_s = prepared[1]  # the workspace's occupancy grid, when built here (the query's too)
        self.started = time.perf_counter()  # a query's time counts from here
        self._future: Future = _worker().submit(_retrieve, kind, retriever, checker, start, goal, config, prepared)

    def poll(self) -> Sampler | None:
        """The retrieved sampler once ready, else None; re-raises the retrieval's error."""
        return self._future.result().sampler if self._future.done() else None

    def wait(self) -> Retrieval:
        """Block until the retrieval ends: make_sampler's Retrieval."""
        return self._future.result()


class DeferredRetrieval:
    """Retrieval on demand (firewarp's extension, not the paper's protocol): the planner starts with
    uniform samples; after `after` iterations (`due_in`, `KernelPlanner.solve(pending_due=...)`) its
    poll builds the workspace's local grids and retrieves, on the planner's thread, inside the query's
    time, and the planner takes the sampler between two chunks, its trees kept. A query solved within
    `after` iterations pays nothing for experience (on easy problems retrieval costs more than the
    whole plan); counting iterations, not seconds, keeps the switch independent of machine speed.
    `at_once()`, if given, is asked at the first `due_in` (after the planner's first reset): true retrieves
    then (firewarp's enclosed goals: `KernelPlanner.goal_blocked_directions`).
    """

    def __init__(self, kind: str, problem_scene, start, goal, checker, db_path=None, model_path=None,
                 config: RetrievalConfig = RetrievalConfig(), after: int = 0,
                 at_once: Callable[[], bool] | None = None):
        if kind == "uniform":
            raise ValueError(f"sampler {kind!r} retrieves nothing: plan with uniform sampling directly")
        if int(after) != after or after < 0:
            raise ValueError(f"a retrieval is deferred by a whole number of iterations, not {after!r}")
        self._args = (kind, *_prepare(kind, problem_scene, checker, db_path, model_path, config, workspace=False))
        self._start, self._goal, self._config, self.after = start, goal, config, int(after)
        self._at_once = at_once  # asked once, at the first `due_in`: True retrieves then (an enclosed goal)
        self.occupancy_s = 0.0  # built inside the query's time (reported in the retrieval's stats)
        self.retrieval: Retrieval | None = None  # once retrieved

    def due_in(self, iterations: int) -> int:
        """Iterations left before the retrieval is due, given the query's so far (0 from the first call on
        where `at_once()` said so then)."""
        if self._at_once is not None:
            at_once, self._at_once = self._at_once(), None
            if at_once:
                self.after = 0
        return max(0, self.after - int(iterations))

    def poll(self) -> Sampler | None:
        """Retrieves (once; the caller polls when `due_in` says so) and returns the sampler."""
        if self.retrieval is None:
            kind, checker, retriever, (setup_s, _) = self._args
            occupancy_s = _workspace_time(kind, retriever, checker)
            self.retrieval = _retrieve(kind, retriever, checker, self._start, self._goal, self._config,
                                       (setup_s, occupancy_s))
        return self.retrieval.sampler

    def wait(self) -> Retrieval | None:
        """The retrieval, or None if the query ended before it was due."""
        return self.retrieval
