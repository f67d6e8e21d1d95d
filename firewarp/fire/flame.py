"""FLAME's experience database (Chamzas et al., ICRA 2021) as its authors' code builds it.

Read from KavrakiLab/pyre: `src/flame.cpp` (Flame::extractPrimitives, fillGrid, createEntries,
setBiasedSampler), `src/database.cpp` (Database::add, nearestR, vectorize), `src/distances.cpp`
(octoDistance, transformDistance), `src/biased_sampler.cpp`, `scripts/process.cpp`, `scripts/merge.cpp`,
`configs/flame_params_*.yaml`, and robowflex's `Scene::distanceToObject`.

- Local primitives (extractPrimitives / fillGrid): the octomap's nodes at depth `octo_min_depth` 14 of
  its 16 levels, each a 4^3 grid of leaf voxels centred on the node; only a grid with at least one
  occupied voxel becomes a primitive (an unknown voxel counts as empty). Here: the 4^3-voxel blocks of
  the 2 cm occupancy grid (`Checker.packed_occupancy`, `fire.primitives.local_grids`): the same
  lattice and 64-bit codes as FIRE's local grids, non-empty ones only.
- Entries (createEntries): for every waypoint of the training path and every primitive, a box the
  size of the grid is put at the grid's centre and <grid : waypoint> is stored when
  `distanceToObject(state, box) <= 0`, i.e. when any link of the robot model (all of them, not only
  the planning group: robowflex enables every link against the box) touches the grid's cube. An
  empty grid is no primitive, so the body touching it stores nothing. Here the robot's geometry is
  its collision spheres (all 111, every link): sphere s touches grid g when the distance from its
  centre to g's cube is <= its radius (`body_grids`).
- Workspace: pyre builds FLAME's entries in the sensed scene (`process.cpp` passes `scene_sensed`,
  the octomap; SPARK gets the geometric one). Here the workspace is the problem's scene as the
  checker holds it: geometric primitives, or a point cloud under the voxel backend.
- Waypoints: pyre ties every waypoint of the path file it is given (`process.cpp`, no shortcutting
  of its own). Here, as the FIRE paper compares it and as FIRE's Alg. 1 does, the waypoints are the
  critical samples of the shortcut training path (`mining.process_experience`'s greedy
  shortcutting, `FlameConfig.shortcut_rounds` random rounds after it).
- Storage (Database::add): entries whose grids are equal (occupancy and pose) are merged and their
  waypoints pooled. Here one `FireDatabase` entry per (waypoint, grid) pair; the retriever pools
  them per (lattice key, code). FLAME's primitive is the grid alone: the entries' projection columns
  carry nothing (`entry_proj` 0, one zero `entry_x_proj` column, `num_projections` 1) and
  `problem_target` holds the goal (FLAME has no TARGET); `entry_prev` / `entry_next` follow FIRE's
  rule and are unused. `db.meta["flame"]` (`{"grids": "body", ...}`) marks the kind.
- Retrieval (setBiasedSampler, `baselines.FlameRetriever`): every occupied local grid of the new
  workspace asks for the database primitives within distance 0.1 of FlamePrimitive::distance =
  octoDistance (0 when every voxel agrees, else 1) + transformDistance(a = 0.5) = 0.5 |dt| +
  0.5 angle; the grids' poses are translations, so a match is the same 64 voxels and centres at most
  0.2 m apart (`FLAME_MATCH_RADIUS`). The retrieved waypoints become the GMM, one component per
  distinct waypoint (BiasedStateSampler), sigma 0.2.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Callable

import numpy as np

from .database import DatabaseFormatError, FireDatabase
from .mining import new_problems
from .primitives import LW_SIDE_VOXELS, LocalGrids, local_grids

FLAME_KIND = "body"  # db.meta["flame"]["grids"]: waypoints tied to the grids the robot's body touches
FLAME_MATCH_RADIUS = 0.2  # m: pyre's nearestR radius 0.1 over 0.5 * |dt| (same occupancy: octoDistance 0)
_BIAS = np.int64(1 << 20)  # lattice keys packed 21 bits an axis (+-84 km of 8 cm grids)


@dataclass(frozen=True)
class FlameConfig:
    shortcut_rounds: int = 0  # random partial shortcuts after greedy vertex shortcutting (as FIRE's Alg. 1)
    seed: int = 0  # of those rounds' draws (problem i draws from default_rng([seed, i]))

    def __post_init__(self):
        if int(self.shortcut_rounds) != self.shortcut_rounds or self.shortcut_rounds < 0:
            raise ValueError(f"shortcut_rounds must be a whole number >= 0, got {self.shortcut_rounds}")

    def meta(self) -> dict:
        """db.meta["flame"]: the kind (a loader's test) and how the entries were made."""
        return {"grids": FLAME_KIND, "geometry": "collision spheres, every link", "occupied_only": True,
                "waypoints": "critical samples of the shortcut path", "side_voxels": LW_SIDE_VOXELS,
                **asdict(self)}

    @classmethod
    def from_meta(cls, meta: dict) -> "FlameConfig":
        return cls(**{k: meta[k] for k in cls.__dataclass_fields__ if k in meta})


def is_flame_database(db: FireDatabase) -> bool:
    flame = db.meta.get("flame")
    return isinstance(flame, dict) and flame.get("grids") == FLAME_KIND


def require_flame_database(db: FireDatabase, where: str = "the database") -> None:
    """Raise DatabaseFormatError (one line) unless `db` was built by FLAME's Alg. 1 (`mine --flame`)."""
    if not is_flame_database(db):
        what = ("FIRE's Alg. 1 (grids holding the link projections)" if db.meta.get("mining") is not None
                or db.num_projections > 1 else "something other than 'firewarp mine --flame'")
        raise DatabaseFormatError(f"{where} was built by {what}; FLAME needs a database of the grids the robot's "
                                  f"body touches: build it with 'firewarp mine DIRECTORY --out FILE --flame'")


def new_flame_database(robot, side: float = LW_SIDE_VOXELS * 0.02) -> FireDatabase:
    """An empty FLAME database for `robot` (its primitives carry no projection: one zero column)."""
    return FireDatabase(dof=robot.dof, num_projections=1, side=side)


def pack_keys(keys: np.ndarray) -> np.ndarray:
    """(..., 3) int lattice keys -> (...,) int64, ordered as the keys in C order."""
    k = np.asarray(keys, np.int64) + _BIAS
    if k.size and (k.min() < 0 or k.max() >= 2 * _BIAS):
        raise ValueError("a local grid's lattice key is out of range")
    return (k[..., 0] << np.int64(42)) | (k[..., 1] << np.int64(21)) | k[..., 2]


def body_grids(checker, waypoints, grids: LocalGrids | None = None) -> tuple[np.ndarray, np.ndarray]:
    """FLAME's createEntries test for every (waypoint, occupied local grid): the grids the robot's
    collision spheres touch (distance from a sphere's centre to the grid's cube <= its radius).

    -> (w, g): waypoint rows and rows of `grids` (default: the checker's workspace), sorted by (w, g).
    Batched: one FK launch for all waypoints; per group of spheres of one size, numpy over (waypoints
    x spheres x the cells of their bounding boxes); candidate cells are looked up among the occupied
    grids by their packed keys."""
    robot = checker.robot
    grids = local_grids(checker.packed_occupancy) if grids is None else grids
    waypoints = np.asarray(waypoints, np.float64).reshape(-1, robot.dof)
    none = (np.zeros(0, np.int64), np.zeros(0, np.int64))
    if len(waypoints) == 0 or len(grids) == 0:
        return none
    side = float(grids.side)
    centers = checker.sphere_centers(waypoints).astype(np.float64)  # (W, S, 3)
    radii = np.asarray(robot.sphere_radius, np.float64)
    grid_packed = pack_keys(grids.keys)
    order = np.argsort(grid_packed, kind="stable")
    sorted_packed = grid_packed[order]
    span = (np.floor(2 * radii / side) + 2).astype(np.int64)  # cells per axis that a sphere's box can cross
    found_w, found_g = [], []
    for n in np.unique(span):
        s = np.flatnonzero(span == n)
        c = centers[:, s]  # (W, s, 3)
        r = radii[s][None, :, None]  # (1, s, 1)
        first = np.floor((c - r) / side).astype(np.int64)  # (W, s, 3)
        steps = np.arange(n, dtype=np.int64)
        offsets = np.stack(np.meshgrid(steps, steps, steps, indexing="ij"), axis=-1).reshape(-1, 3)
        cells = first[:, :, None, :] + offsets[None, None]  # (W, s, n^3, 3)
        lo = cells * side
        gap = np.maximum(np.maximum(lo - c[:, :, None], c[:, :, None] - (lo + side)), 0.0)
        touch = np.einsum("wsck,wsck->wsc", gap, gap) <= r * r  # (W, s, n^3)
        w_idx, _, _ = np.nonzero(touch)
        packed = pack_keys(cells[touch])
        pos = np.minimum(np.searchsorted(sorted_packed, packed), len(sorted_packed) - 1)
        hit = sorted_packed[pos] == packed  # an occupied grid (pyre: the only primitives)
        found_w.append(w_idx[hit])
        found_g.append(order[pos[hit]])
    pairs = np.unique(np.stack([np.concatenate(found_w), np.concatenate(found_g)], axis=1), axis=0)
    if len(pairs) == 0:
        return none
    return pairs[:, 0].astype(np.int64), pairs[:, 1].astype(np.int64)


def flame_experience(checker, start, goal, path, cfg: FlameConfig, rng: np.random.Generator) -> dict:
    """FLAME's Alg. 1 for one solved problem: the shortcut path's critical samples, each tied to the
    occupied local grids the robot's body touches there. -> samples (W, D), entries (columns of
    `FireDatabase.add_problem`), num_grids (occupied local grids of the workspace)."""
    from ..planning.shortcut import PathShortcutter

    dof = checker.robot.dof
    path = np.asarray(path, np.float64)
    if path.ndim != 2 or path.shape[1] != dof or len(path) < 2:
        raise ValueError(f"a training path must be (N >= 2, {dof}), got {path.shape}")
    seed = int(rng.integers(2**31 - 1)) if cfg.shortcut_rounds else 0  # greedy alone draws nothing
    samples = PathShortcutter(checker, cfg.shortcut_rounds, verify=False)(path, seed)
    grids = local_grids(checker.packed_occupancy)
    w, g = body_grids(checker, samples, grids)
    last = len(samples) - 1
    entries = {"key": grids.keys[g], "code": grids.codes[g], "proj": np.zeros(len(w), np.int16),
               "x_proj": np.zeros((len(w), 1), np.float32), "sample": w,
               "prev": np.maximum(w - 1, 0), "next": np.minimum(w + 1, last)}
    return {"samples": samples, "entries": entries, "num_grids": len(grids), "side": grids.side}


def add_flame_experiences(db: FireDatabase, problems, paths, robot, cfg: FlameConfig, backend: str = "primitives",
                          device: str | None = None, progress: Callable[[dict], None] | None = None) -> int:
    """FLAME's Alg. 1 for each (problem, path), appended to `db` (a FLAME database, or an empty one,
    which becomes one); problems already in it are skipped. -> problems added."""
    if db.num_problems and not is_flame_database(db):
        require_flame_database(db)
    if db.num_projections != 1 or db.dof != robot.dof:
        raise ValueError(f"a FLAME database holds {robot.dof} joints and 1 (empty) projection column; this one "
                         f"{db.dof} and {db.num_projections}")
    db.meta["flame"] = cfg.meta()
    added = 0
    for problem, path, source, checker, rng in new_problems(db, problems, paths, robot, backend, device, cfg.seed,
                                                            progress):
        out = flame_experience(checker, problem.start, problem.goal, path, cfg, rng)
        if not np.isclose(out["side"], db.side):
            raise ValueError(f"problem {problem.id}: local grids of {out['side']} m, the database's are {db.side} m")
        db.add_problem(problem.id, source, np.asarray(problem.goal, np.float64), True, out["samples"], out["entries"])
        added += 1
        if progress:
            progress({"problem": problem.id, "entries": len(out["entries"]["sample"]), "grids": out["num_grids"],
                      "samples": len(out["samples"]), "path_samples": 0})
    return added


def match_offsets(side: float, radius: float = FLAME_MATCH_RADIUS) -> np.ndarray:
    """(K, 3) lattice offsets d with side * |d| <= radius: the grid positions FLAME's retrieval radius
    reaches from a grid (81 for 8 cm grids and 0.2 m; radius 0: the grid itself)."""
    if not radius >= 0 or not side > 0:
        raise ValueError(f"need a match radius >= 0 and a grid side > 0, got {radius} and {side}")
    n = int(np.floor(radius / side + 1e-9))
    steps = np.arange(-n, n + 1, dtype=np.int64)
    d = np.stack(np.meshgrid(steps, steps, steps, indexing="ij"), axis=-1).reshape(-1, 3)
    keep = np.einsum("ij,ij->i", d, d) * side * side <= radius * radius * (1 + 1e-9)
    return d[keep]
