"""Workspaces: MBM scene YAML (boxes, cylinders, spheres) or point clouds, and their 2 cm voxel grids.

Every scene also has an occupancy grid over the robot's reachable workspace: FIRE's local grids are
cut from it, and the `voxels` collision backend reads its distance field.
"""

from __future__ import annotations

import functools
import operator
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from scipy import ndimage

from . import yamlio
from .device import RecordedLaunch, init_warp

VOXEL_SIZE = 0.02
PRIMITIVE_KINDS = ("box", "cylinder", "sphere")


class SceneFormatError(ValueError):
    """A scene file that cannot be read as an MBM planning scene or a point cloud."""


def quat_to_matrix(q_xyzw) -> np.ndarray:
    """(..., 4) quaternions (x, y, z, w; normalised here) -> (..., 3, 3) rotation matrices; elementwise,
    so one quaternion gets the same matrix alone as in a batch."""
    q = np.asarray(q_xyzw, np.float64)
    x, y, z, w = np.moveaxis(q / np.sqrt(np.sum(q * q, axis=-1, keepdims=True)), -1, 0)
    return np.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
        2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
        2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y),
    ], axis=-1).reshape(q.shape[:-1] + (3, 3))


@dataclass(frozen=True)
class Primitive:
    """A solid obstacle in the robot's base frame (MoveIt's shape_msgs conventions).

    box dims: full side lengths; cylinder dims: (height, radius), axis along local z; sphere: (radius,).
    """

    name: str
    kind: str
    dims: tuple[float, ...]
    position: np.ndarray
    quaternion: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.0, 1.0]))

    def __post_init__(self):
        expected = {"box": 3, "cylinder": 2, "sphere": 1}
        if self.kind not in expected:
            raise SceneFormatError(f"{self.name}: unknown primitive type {self.kind!r}; "
                                   f"supported: {', '.join(PRIMITIVE_KINDS)}")
        if len(self.dims) != expected[self.kind] or not all(np.isfinite(d) and d > 0 for d in self.dims):
            raise SceneFormatError(f"{self.name}: {self.kind} needs {expected[self.kind]} positive "
                                   f"dimensions, got {list(self.dims)}")
        position = np.asarray(self.position, np.float64)
        if position.shape != (3,) or not np.isfinite(position).all():
            raise SceneFormatError(f"{self.name}: position must be 3 finite numbers, got {list(position.ravel())}")
        if not np.isfinite(np.linalg.norm(self.quaternion)) or np.linalg.norm(self.quaternion) < 1e-9:
            raise SceneFormatError(f"{self.name}: orientation {list(self.quaternion)} is not a rotation")

    @functools.cached_property
    def rotation(self) -> np.ndarray:
        """The 3x3 rotation of `quaternion` (read-only; computed once: voxelising a scene reads it often)."""
        rot = quat_to_matrix(self.quaternion)
        rot.flags.writeable = False
        return rot

    def half_extents(self) -> np.ndarray:
        """Half sizes along the local axes (a bounding box in the primitive's frame)."""
        if self.kind == "box":
            return np.asarray(self.dims) / 2
        if self.kind == "cylinder":
            return np.array([self.dims[1], self.dims[1], self.dims[0] / 2])
        return np.full(3, self.dims[0])

    def bounding_radius(self) -> float:
        return float(np.linalg.norm(self.half_extents())) if self.kind != "sphere" else self.dims[0]

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Exact signed distance from world points (N,3) to the solid."""
        x = (np.asarray(points) - self.position) @ self.rotation
        if self.kind == "box":
            d = np.abs(x) - self.half_extents()
            return np.linalg.norm(np.maximum(d, 0), axis=-1) + np.minimum(d.max(-1), 0)
        if self.kind == "cylinder":
            d = np.stack([np.linalg.norm(x[:, :2], axis=-1) - self.dims[1], np.abs(x[:, 2]) - self.dims[0] / 2], -1)
            return np.linalg.norm(np.maximum(d, 0), axis=-1) + np.minimum(d.max(-1), 0)
        return np.linalg.norm(x, axis=-1) - self.dims[0]

    def world_aabb(self) -> tuple[np.ndarray, np.ndarray]:
        extent = np.abs(self.rotation) @ self.half_extents()
        return self.position - extent, self.position + extent


@dataclass(frozen=True)
class PrimitiveTable:
    """A scene's primitives as arrays, one row each: what the uploader and the voxeliser read."""

    primitives: tuple  # the Primitive objects of the rows (`Scene.primitive_table` keeps it while they stay)
    code: np.ndarray  # (n,) the kernels' shape codes (`kernels.types.PRIM_CODES`)
    position: np.ndarray  # (n, 3)
    rotation: np.ndarray  # (n, 3, 3) local -> world
    half_extents: np.ndarray  # (n, 3) the local bounding box (`Primitive.half_extents`)
    aabb_half: np.ndarray  # (n, 3) the world bounding box is position -/+ aabb_half
    size: np.ndarray  # (n, 3) the kernels' sizes: box half extents; cylinder radius, half height, 0; sphere radius, 0, 0
    bound_radius: np.ndarray  # (n,)
    is_box: np.ndarray  # (n,) bool
    is_sphere: np.ndarray
    upright: np.ndarray  # turned about z alone (its z axis the world's, exactly)
    voxel_rows: np.ndarray  # (n, 20) the voxeliser's (`kernels/voxelize.py`'s PRIM_COLUMNS)
    tilted_cylinders: np.ndarray  # rows the voxeliser leaves to the host's per-voxel test

    @classmethod
    def of(cls, prims) -> "PrimitiveTable":
        from .kernels.types import PRIM_CODES

        prims = tuple(prims)
        n = len(prims)
        rot = np.array([p.rotation for p in prims], np.float64).reshape(n, 3, 3)
        position = np.array([p.position for p in prims], np.float64).reshape(n, 3)
        half = np.array([p.half_extents() for p in prims], np.float64).reshape(n, 3)
        bound = np.array([p.bounding_radius() for p in prims], np.float64)
        code = np.array([PRIM_CODES[p.kind] for p in prims], np.float64)
        is_box = np.array([p.kind == "box" for p in prims], bool)
        is_sphere = np.array([p.kind == "sphere" for p in prims], bool)
        size = np.where(is_box[:, None], half, 0.0)  # (spheres: radius, 0, 0; cylinders: radius, half height, 0)
        size[~is_box, 0] = half[~is_box, 0]
        size[~is_box & ~is_sphere, 1] = half[~is_box & ~is_sphere, 2]
        upright = (rot[:, 2, 0] == 0.0) & (rot[:, 2, 1] == 0.0) & (rot[:, 0, 2] == 0.0) & (rot[:, 1, 2] == 0.0) \
            & (np.abs(rot[:, 2, 2]) == 1.0)
        aabb = np.einsum("nij,nj->ni", np.abs(rot), half)
        rows = np.concatenate([position, rot.reshape(n, 9), size, aabb, code[:, None], upright[:, None]], axis=1)
        rows[is_sphere, 14] = 1.0  # (the round test's sphere flag)
        arrays = (code, position, rot, half, aabb, size, bound, is_box, is_sphere, upright, rows,
                  np.flatnonzero(~is_box & ~is_sphere & ~upright))
        for a in arrays:
            a.flags.writeable = False
        return cls(prims, *arrays)


@dataclass
class Scene:
    primitives: list[Primitive] = field(default_factory=list)
    points: np.ndarray | None = None
    name: str = ""

    @property
    def is_point_cloud(self) -> bool:
        return self.points is not None

    def primitive_table(self) -> PrimitiveTable:
        """The primitives as arrays, made once while `primitives` holds the same objects (the checker's
        upload makes it; the occupancy grids read it again)."""
        kept = self.__dict__.get("_table")
        prims = self.primitives
        if kept is None or len(kept.primitives) != len(prims) or any(map(operator.is_not, kept.primitives, prims)):
            kept = self.__dict__["_table"] = PrimitiveTable.of(prims)
        return kept

    @classmethod
    def from_mbm_yaml(cls, path: str | Path) -> "Scene":
        path = Path(path)
        try:
            data = yamlio.safe_load(path.read_text())
        except (OSError, yaml.YAMLError) as exc:
            raise SceneFormatError(f"{path}: cannot read scene YAML: {exc}") from exc
        if not isinstance(data, dict) or not isinstance(data.get("world"), dict):  # (a cut file often lacks it)
            raise SceneFormatError(f"{path}: not a MoveIt planning scene (no 'world' mapping)")
        objects = data["world"].get("collision_objects") or []
        if not isinstance(objects, list):
            raise SceneFormatError(f"{path}: world.collision_objects must be a list")
        prims = []
        for obj in objects:
            try:
                frame = (obj.get("header") or {}).get("frame_id", "base_link")
                if frame not in ("base_link", "", None):
                    raise SceneFormatError(f"{path}: object {obj.get('id')} is in frame {frame!r}; "
                                           "only base_link is supported")
                shapes, poses = obj.get("primitives") or [], obj.get("primitive_poses") or []
                if len(shapes) != len(poses):
                    raise SceneFormatError(f"{path}: object {obj.get('id')} has {len(shapes)} "
                                           f"primitives but {len(poses)} poses")
                if obj.get("meshes"):
                    raise SceneFormatError(f"{path}: object {obj.get('id')} has meshes; firewarp "
                                           "reads primitives only (convert meshes to a point cloud)")
                for k, (shape, pose) in enumerate(zip(shapes, poses)):
                    name = obj["id"] if len(shapes) == 1 else f"{obj['id']}#{k}"
                    prims.append(Primitive(name=str(name), kind=shape["type"],
                                           dims=tuple(float(v) for v in shape["dimensions"]),
                                           position=np.asarray(pose["position"], np.float64),
                                           quaternion=np.asarray(pose.get("orientation", [0, 0, 0, 1]), np.float64)))
            except (KeyError, TypeError, ValueError) as exc:
                if isinstance(exc, SceneFormatError):
                    raise
                raise SceneFormatError(f"{path}: malformed collision object {obj!r:.120}: {exc}") from exc
        return cls(primitives=prims, name=path.stem)

    @classmethod
    def from_points(cls, source, name: str = "") -> "Scene":
        """A point cloud in the base frame: an (N,3) array, a .npy file or a .ply/.pcd-like mesh file."""
        if isinstance(source, (str, Path)):
            path = Path(source)
            if not path.exists():
                raise SceneFormatError(f"{path}: no such point-cloud file")
            if path.suffix == ".npy":
                pts = np.load(path)
            else:
                import trimesh

                try:
                    loaded = trimesh.load(path, process=False)
                except Exception as exc:
                    raise SceneFormatError(f"{path}: cannot read point cloud: {exc}") from exc
                pts = np.asarray(loaded.vertices)
            name = name or path.stem
        else:
            pts = np.asarray(source)
        pts = np.asarray(pts, np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3 or not np.isfinite(pts).all():
            raise SceneFormatError(f"point cloud must be a finite N x 3 array, got shape {pts.shape}")
        return cls(points=pts, name=name)


@dataclass(frozen=True)
class VoxelGrid:
    """An axis-aligned grid; voxel (i,j,k) spans origin + [i,i+1) * size (per axis)."""

    origin: np.ndarray
    shape: tuple[int, int, int]
    size: float = VOXEL_SIZE

    @classmethod
    def covering(cls, lo, hi, size: float = VOXEL_SIZE) -> "VoxelGrid":
        lo = np.floor(np.asarray(lo) / size) * size
        shape = tuple(int(n) for n in np.ceil((np.asarray(hi) - lo) / size - 1e-9))
        return cls(origin=lo, shape=shape, size=size)

    def centers(self, index: np.ndarray) -> np.ndarray:
        return self.origin + (np.asarray(index) + 0.5) * self.size

    @functools.cached_property
    def key(self) -> tuple:
        """(origin, size, shape) in plain floats and ints, made once: the voxeliser's kept layouts and
        parameters are found by it."""
        return tuple(np.asarray(self.origin, np.float64).tolist()), float(self.size), tuple(int(v) for v in self.shape)

    def index_range(self, lo, hi) -> tuple[np.ndarray, np.ndarray]:
        """Voxel index box [start, stop) touching the world box [lo, hi], clipped to the grid."""
        shape = np.asarray(self.shape)
        start = np.floor((np.asarray(lo) - self.origin) / self.size).astype(int)
        stop = np.floor((np.asarray(hi) - self.origin) / self.size).astype(int) + 1
        return np.minimum(np.maximum(start, 0), shape), np.minimum(np.maximum(stop, 0), shape)  # (np.clip: slower)


def workspace_bounds(robot, margin: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned box holding every robot sphere over the whole joint range.

    Each moving sphere lies within its lever arm of the first revolute joint's origin, whose height
    varies with the prismatic torso; static spheres are added as they are.
    """
    q_lo, q_hi = np.zeros(robot.dof), np.zeros(robot.dof)
    for link, q in enumerate(robot.link_q_index):
        if q >= 0 and robot.link_joint_type[link] == 2:
            q_lo[q], q_hi[q] = robot.lower[q], robot.upper[q]
    frames_lo, frames_hi = robot._link_frames_at(q_lo), robot._link_frames_at(q_hi)
    centers_lo = np.einsum("sij,sj->si", frames_lo[robot.sphere_link],
                           np.c_[robot.sphere_center, np.ones(robot.num_spheres)])[:, :3]
    lo = (centers_lo - robot.sphere_radius[:, None]).min(0)
    hi = (centers_lo + robot.sphere_radius[:, None]).max(0)
    revolute = [i for i in range(len(robot.link_names)) if robot.link_joint_type[i] == 1]
    if revolute:
        pivot = revolute[0]
        desc = robot._descendant_mask()[pivot][robot.sphere_link]
        reach = (np.linalg.norm(centers_lo[desc] - frames_lo[pivot][:3, 3], axis=1)
                 + robot.sphere_radius[desc]).max()
        for frames in (frames_lo, frames_hi):
            lo = np.minimum(lo, frames[pivot][:3, 3] - reach)
            hi = np.maximum(hi, frames[pivot][:3, 3] + reach)
    return lo - margin, hi + margin


def _box_overlaps_voxels(prim: Primitive, centers: np.ndarray, half: float) -> np.ndarray:
    """Separating-axis test of an oriented box against axis-aligned cubes (exact)."""
    rot, ext = prim.rotation, prim.half_extents()
    axes = [np.eye(3)[i] for i in range(3)] + [rot[:, i] for i in range(3)]
    axes += [np.cross(np.eye(3)[i], rot[:, j]) for i in range(3) for j in range(3)]
    t = centers - prim.position
    overlap = np.ones(len(centers), bool)
    for axis in axes:
        if np.linalg.norm(axis) < 1e-9:
            continue
        r_cube = half * np.abs(axis).sum()
        r_box = (ext * np.abs(rot.T @ axis)).sum()
        overlap &= np.abs(t @ axis) <= r_cube + r_box
    return overlap


def _overlaps_voxels(prim: Primitive, centers: np.ndarray, half: float) -> np.ndarray:
    """Whether the primitive overlaps the cubes of half-side `half` at these centres, the occupancy's
    definition: boxes and spheres exactly; a cylinder when the solid comes within the cube's
    circumradius of its centre (conservative)."""
    if prim.kind == "box":
        return _box_overlaps_voxels(prim, centers, half)
    if prim.kind == "sphere":  # exact: distance from the sphere centre to the cube
        gap = np.maximum(np.abs(centers - prim.position) - half, 0)
        return np.linalg.norm(gap, axis=1) <= prim.dims[0]
    return prim.signed_distance(centers) <= half * np.sqrt(3)


# The voxeliser (`OccupancyGrid.from_scene`) sets, per primitive, what `_overlaps_voxels` says of every
# voxel of its bounding box, without testing each voxel. A voxel within this distance (m) of the end of
# a run it computes takes `_overlaps_voxels` itself: the two agree to ~1e-15 m elsewhere.
_EDGE_TOL = 1e-8


class _DenseTarget:
    """A bool (nx, ny, nz) grid the voxeliser fills (its kernels write the same memory as uint8)."""

    def __init__(self, grid: VoxelGrid):
        self.occupied = np.zeros(grid.shape, bool)
        self.array = self.occupied.view(np.uint8)
        self.offset = (0, 0, 0)

    def set(self, index: np.ndarray) -> None:
        self.occupied[tuple(np.asarray(index, np.int64).reshape(-1, 3).T)] = True

    def device_array(self, wp):
        """The kernel's view of the grid (the same memory)."""
        return wp.array(self.array, dtype=wp.uint8, device="cpu", copy=False)


@functools.lru_cache(maxsize=64)
def _packed_layout(origin: tuple, size: float, shape: tuple, side: int):
    """A grid's place in the world lattice of side^3 blocks -> (lattice index of block 0 (3,) int64, read-only,
    voxel 0's place in block 0, the blocks' array shape, voxel 0's world index in plain ints); kept per grid
    (a query near one place asks again)."""
    g0 = np.round(np.asarray(origin) / size).astype(np.int64)  # world index of voxel 0
    first = np.floor_divide(g0, side)
    offset = tuple(int(v) for v in g0 - first * side)
    first.setflags(write=False)
    return first, offset, tuple(int(n) for n in -(-(np.asarray(shape) + offset) // side)), tuple(g0.tolist())


class _PackedTarget:
    """The grid in 4^3-voxel blocks of the world lattice (`PackedOccupancy`), one uint64 per block.

    Its buffers (the blocks, and the lists the kernel writes of the non-empty ones) come from a pool
    per shape, the blocks all zero (`release` clears those set): a fresh array's pages cost more than
    voxelising an MBM scene's primitives. `listed` >= 0: the kernel listed that many blocks and
    cleared them (`blocks`); -1: read the array.
    """

    SIDE = 4
    POOL = 2  # buffers kept per shape
    _pool: dict = {}
    _pool_lock = threading.Lock()

    def __init__(self, grid: VoxelGrid):
        self.first, self.offset, self.shape, self.voxel0 = _packed_layout(*grid.key, self.SIDE)
        with self._pool_lock:
            free = self._pool.get(self.shape)
            self._buffers = free.pop() if free else None
        if self._buffers is None:
            self._buffers = {"array": np.zeros(self.shape, np.uint64)}
        self.array = self._buffers["array"]
        self.listed = -1
        self.touched = (self.shape, (0, 0, 0))  # blocks [lo, hi) that hold every voxel `set` set

    def set(self, index: np.ndarray) -> None:
        if self.listed >= 0:
            raise RuntimeError("the packed target's blocks were listed and cleared: set voxels before")
        a = np.asarray(index, np.int64).reshape(-1, 3) + self.offset
        block, local = np.divmod(a, self.SIDE)
        if len(block):
            lo, hi = self.touched
            self.touched = (tuple(int(v) for v in np.minimum(lo, block.min(0))),
                            tuple(int(v) for v in np.maximum(hi, block.max(0) + 1)))
        bits = np.left_shift(np.uint64(1), (local[:, 0] * 16 + local[:, 1] * 4 + local[:, 2]).astype(np.uint64))
        np.bitwise_or.at(self.array, tuple(block.T), bits)

    def device_array(self, wp):
        """The kernel's view of the blocks (the same memory), kept with them."""
        if "device" not in self._buffers:
            self._buffers["device"] = wp.array(self.array, dtype=wp.uint64, device="cpu", copy=False)
        return self._buffers["device"]

    def block_buffers(self, wp):
        """The kernel's list of non-empty blocks: (indices (B, 3), codes (B,), count (1,), count's host view)."""
        if "blocks" not in self._buffers:
            count = wp.zeros(1, dtype=wp.int32, device="cpu")
            index, codes = (wp.zeros((self.array.size, 3), dtype=wp.int32, device="cpu"),
                            wp.zeros(self.array.size, dtype=wp.uint64, device="cpu"))
            self._buffers["blocks"] = (index, codes, count, count.numpy())
            self._buffers["blocks_host"] = (index.numpy(), codes.numpy())  # (a .numpy() per query costs ~20 µs)
        return self._buffers["blocks"]

    def blocks(self) -> tuple[np.ndarray, np.ndarray]:
        """(keys (G, 3) int64 lattice indices, codes (G,) uint64) of the non-empty blocks, C order."""
        if self.listed >= 0:
            index, codes = self._buffers["blocks_host"]
            return np.add(index[:self.listed], self.first, dtype=np.int64), codes[:self.listed].copy()
        flat = self.array.reshape(-1)
        nonempty = np.flatnonzero(flat)
        keys = np.stack(np.unravel_index(nonempty, self.shape), axis=1).astype(np.int64) + self.first
        codes = flat[nonempty]
        flat[nonempty] = 0  # (cleared for the pool)
        self.listed = len(codes)
        return keys, codes

    def release(self) -> None:
        """Give the buffers back (after `blocks`: the array is all zero again)."""
        with self._pool_lock:
            free = self._pool.setdefault(self.shape, [])
            if len(free) < self.POOL:
                free.append(self._buffers)
        self._buffers = self.array = None


def _voxelize(scene: "Scene", grid: VoxelGrid, target, clip: tuple | None = None) -> None:
    """Mark in `target` (_DenseTarget or _PackedTarget) the voxels of the scene's points and those its
    primitives overlap (`_overlaps_voxels`), as `OccupancyGrid.from_scene` documents; with `clip`
    ((3,) start, (3,) stop voxel indices) only those of that box. The primitives' tables are built for
    all of them at once (per-primitive Python cost more than the kernels)."""
    lo, hi = ((0, 0, 0), tuple(grid.shape)) if clip is None else clip
    if scene.is_point_cloud:
        idx = np.floor((scene.points - grid.origin) / grid.size).astype(int)
        inside = np.all((idx >= lo) & (idx < hi), axis=1)
        target.set(idx[inside])
    prims = scene.primitives
    if not prims:
        return
    half = grid.size / 2
    t = scene.primitive_table()
    for i in t.tilted_cylinders:  # every voxel of the bounding box
        start, stop = grid.index_range(t.position[i] - t.aabb_half[i], t.position[i] + t.aabb_half[i])
        start, stop = np.maximum(start, lo), np.minimum(stop, hi)  # (within the clip box)
        if (stop > start).all():
            index = np.stack(np.meshgrid(*[np.arange(a, b) for a, b in zip(start, stop)], indexing="ij"),
                             -1).reshape(-1, 3)
            target.set(index[_overlaps_voxels(prims[i], grid.centers(index), half)])
    # (last: it may list a packed target's blocks)
    _fill_by_kernels(target, grid, prims, t.voxel_rows, half, (tuple(lo), tuple(hi)))


@functools.lru_cache(maxsize=64)
def _grid_params(wp, origin: tuple, size: float, offset: tuple) -> dict:
    """The voxeliser's grid parameters as Warp values (made once per grid: a query only compares them)."""
    return {"origin": wp.vec3d(*origin), "size": float(size), "half": float(size) / 2, "offset": wp.vec3i(*offset)}


@functools.lru_cache(maxsize=64)
def _vec3i(wp, value: tuple):
    """One Warp vector per value: the recorded launch skips a parameter set to the same object (comparing
    two equal vectors costs ~15 us)."""
    return wp.vec3i(*value)


def _fill_by_kernels(target, grid: VoxelGrid, prims: list, rows: np.ndarray, half: float, clip: tuple) -> None:
    """The primitives' `rows` (`PrimitiveTable.voxel_rows`) by `kernels/voxelize.py`'s one launch into the
    target's array (index boxes, within the `clip` box (start, stop), and tests chosen there); the voxels it
    lists take `_overlaps_voxels`. A
    packed target whose voxels the kernel set alone gets its blocks listed by the launch too
    (`_PackedTarget.listed`)."""
    wp = init_warp()
    packed = isinstance(target, _PackedTarget)
    n = len(rows)
    origin, size, _ = grid.key
    params = _grid_params(wp, origin, size, target.offset)
    with _EDGES_LOCK:  # (the kept buffers: one voxelisation at a time lists into them)
        launch, tables = _voxelizer_launch(wp, packed, n)
        tables["prim"][:n] = rows
        capacity = 0
        while True:  # (listed voxels beyond the buffer: again with room for them; setting voxels twice changes nothing)
            edges, count, count_host, none_listed, edges_host = _edge_buffer(wp, capacity)
            blocks = target.block_buffers(wp) if packed else none_listed
            lo, hi = target.touched if packed else ((0, 0, 0), (0, 0, 0))
            occupied = target.device_array(wp)
            kept, last = (params, occupied, edges, blocks), tables.get("kept")  # the same objects, query after query
            if last is None or any(map(operator.is_not, last, kept)):  # (`set` skips them too, but passing
                # 16 names costs ~20 us with cold caches; `kept` holds them, so no id is reused while compared)
                launch.set(**params, list_blocks=int(packed), occupied_inout=occupied, edge_out=edges,
                           edge_count_out=count, block_out=blocks[0], code_out=blocks[1], block_count_out=blocks[2])
                tables["kept"] = kept
            launch.set(num_prims=n, clip_lo=_vec3i(wp, clip[0]), clip_hi=_vec3i(wp, clip[1]), host_lo=_vec3i(wp, lo),
                       host_hi=_vec3i(wp, hi))
            launch.launch()
            listed = int(count_host[0])
            if listed <= edges.shape[0]:
                break
            capacity = listed
        edge = edges_host[:listed].copy() if listed else None
    if packed:
        target.listed = int(blocks[3][0])  # -1: not listed (voxels were left to the host)
    if edge is None:
        return
    for b in np.unique(edge[:, 0]):
        index = edge[edge[:, 0] == b, 1:].astype(np.int64)
        target.set(index[_overlaps_voxels(prims[int(b)], grid.centers(index), half)])


_LAUNCHES: dict = {}  # per target dtype: the voxeliser's recorded launch and its primitive tables (grown to fit)


def _voxelizer_launch(wp, packed: bool, n: int):
    """The recorded launch of `voxelize.primitives_kernel` for a packed or dense target, with a primitive
    table of at least n rows (the caller holds _EDGES_LOCK) -> (launch, host view of the table); a
    query sets the parameters that changed instead of packing a launch (~0.3 ms) and uploading arrays."""
    kept = _LAUNCHES.get(packed)
    if kept is None or kept[1]["prim"].shape[0] < n:
        from .kernels import voxelize  # (Warp's modules load on first use, not with the scene module)

        rows = max(n, 2 * kept[1]["prim"].shape[0] if kept else 64)
        prim = wp.zeros((rows, voxelize.PRIM_COLUMNS), dtype=wp.float64, device="cpu")
        one = wp.zeros(1, dtype=wp.int32, device="cpu")
        target = wp.zeros((1, 1, 1), dtype=wp.uint64 if packed else wp.uint8, device="cpu")
        launch = wp.launch(voxelize.KERNELS[wp.uint64 if packed else wp.uint8], dim=1,
                           inputs=[wp.vec3d(0.0, 0.0, 0.0), wp.float64(1.0), wp.float64(0.5), wp.vec3i(0, 0, 0),
                                   wp.float64(_EDGE_TOL), wp.vec3i(0, 0, 0), wp.vec3i(0, 0, 0), 0, prim, int(packed),
                                   wp.vec3i(0, 0, 0), wp.vec3i(0, 0, 0)],
                           outputs=[target, wp.zeros((1, 4), dtype=wp.int32, device="cpu"), one,
                                    wp.zeros((1, 3), dtype=wp.int32, device="cpu"),
                                    wp.zeros(1, dtype=wp.uint64, device="cpu"), one],
                           device="cpu", record_cmd=True)
        kept = _LAUNCHES[packed] = (RecordedLaunch(launch), {"prim": prim.numpy(), "arrays": (prim,)})
    return kept


def near_blocks_table(scene: Scene) -> PrimitiveTable | None:
    """The scene's primitive table where the near-blocks kernel may voxelise it alone (`kernels.voxelize.near_blocks`:
    no point cloud, no tilted cylinder; the kernel still reports voxels it leaves to the host), else None."""
    if scene.is_point_cloud:
        return None
    table = scene.primitive_table()
    return None if len(table.tilted_cylinders) else table


class NearBlocksModel:
    """A grid's part of a near-blocks launch (`kernels.voxelize.near_blocks`): its `kernels.types.BlockGrid` (`grid`),
    its packed blocks (`occupied`, all zero between launches), the voxeliser's scratch
    (`scratch`) and how many blocks the grid has (`blocks`: the most a launch can list)."""

    def __init__(self, grid: VoxelGrid):
        from .kernels import types

        wp = init_warp()
        first, offset, shape, voxel0 = _packed_layout(*grid.key, _PackedTarget.SIDE)
        self.blocks = int(np.prod(shape))
        origin, size, _ = grid.key
        self.grid = g = types.BlockGrid()
        g.origin, g.size, g.half, g.offset = wp.vec3d(*origin), wp.float64(size), wp.float64(size / 2), wp.vec3i(*offset)
        g.edge_tol, g.first, g.voxel0 = wp.float64(_EDGE_TOL), wp.vec3i(*(int(v) for v in first)), wp.vec3i(*voxel0)
        g.shape = wp.vec3i(*grid.shape)
        self.occupied = wp.zeros(shape, dtype=wp.uint64, device="cpu")
        self.scratch = [wp.zeros((_EDGE_ROWS, 4), dtype=wp.int32, device="cpu"),
                        wp.zeros(1, dtype=wp.int32, device="cpu"),
                        wp.zeros((self.blocks, 3), dtype=wp.int32, device="cpu")]


class _NearBlocks:
    """`PackedOccupancy.near_points`' recorded launch for one grid: its blocks (all zero between launches), the
    primitive table (`capacity` rows) and the outputs' host views. One launch at a time (_NEAR_LOCK)."""

    MAX_POINTS = 64

    def __init__(self, grid: VoxelGrid, capacity: int):
        from .kernels import voxelize

        wp = init_warp()
        model = NearBlocksModel(grid)
        io = {"prim": wp.zeros((capacity, voxelize.PRIM_COLUMNS), dtype=wp.float64, device="cpu"),
              "point": wp.zeros(self.MAX_POINTS, dtype=wp.vec3, device="cpu"),
              "key": wp.zeros((model.blocks, 3), dtype=wp.int64, device="cpu"),
              "code": wp.zeros(model.blocks, dtype=wp.uint64, device="cpu"),
              "count": wp.zeros(1, dtype=wp.int32, device="cpu")}
        launch = wp.launch(
            voxelize.near_blocks_kernel, dim=1,
            inputs=[model.grid, 0, io["prim"], wp.float64(0.0), io["point"], 0, model.occupied, *model.scratch],
            outputs=[io["key"], io["code"], io["count"]], device="cpu", record_cmd=True)
        self.run, self.capacity, self.model = RecordedLaunch(launch, io, capacity), capacity, model

    def __call__(self, rows: np.ndarray, points: np.ndarray, near: float) -> tuple[np.ndarray, np.ndarray] | None:
        """(keys, codes) of the listed blocks (copies), or None where the kernel left voxels to the host."""
        run = self.run
        run.views["prim"][:len(rows)] = rows
        run.views["point"][:len(points)] = points
        run.set(num_prims=len(rows), num_points=len(points), near=float(near))
        run.launch()
        g = int(run.views["count"][0])
        return None if g < 0 else (run.views["key"][:g].copy(), run.views["code"][:g].copy())


_NEAR_RUNS: dict = {}  # grid key -> _NearBlocks
_NEAR_LOCK = threading.Lock()


_EDGE_ROWS = 1024  # the listed-voxel buffer's first size
_EDGES: list = []  # the voxeliser's listed-voxel buffer (edges, count, count's host view, ..., edges' host view), grown to fit
_EDGES_LOCK = threading.Lock()


def _edge_buffer(wp, capacity: int):
    """The listed voxels' buffer (the caller holds _EDGES_LOCK), rows for at least `capacity`, its count
    zeroed -> (edges, count, count's host view, stand-in block buffers for a dense target, edges' host view)."""
    if not _EDGES or _EDGES[0][0].shape[0] < capacity:
        count = wp.zeros(1, dtype=wp.int32, device="cpu")
        listed = wp.zeros(1, dtype=wp.int32, device="cpu")
        none = (wp.zeros((1, 3), dtype=wp.int32, device="cpu"), wp.zeros(1, dtype=wp.uint64, device="cpu"), listed,
                listed.numpy())
        edges = wp.empty((max(capacity, _EDGE_ROWS), 4), dtype=wp.int32, device="cpu")
        _EDGES[:] = [(edges, count, count.numpy(), none, edges.numpy())]
    host = _EDGES[0][2]
    host[0] = 0
    return _EDGES[0]


@dataclass
class OccupancyGrid:
    """Occupied voxels (a voxel is occupied if any obstacle overlaps it at all) and distance field.

    Built once and then read only: what FIRE derives from a grid is kept per grid object.
    """

    grid: VoxelGrid
    occupied: np.ndarray  # bool (nx, ny, nz)

    @classmethod
    def from_scene(cls, scene: Scene, grid: VoxelGrid) -> "OccupancyGrid":
        """Points mark their voxels; primitives the voxels they overlap (`_overlaps_voxels`).

        The same voxels as testing every voxel of each primitive's bounding box, found without doing so
        (`kernels/voxelize.py`): an upright box (turned about z) is a footprint times a run of layers;
        another box, a sphere or an upright cylinder is one run per voxel column, between the ends of
        the interval where the test holds (the box's slabs; closed forms). Voxels within `_EDGE_TOL` of
        a computed end, the rare unclear column, and tilted cylinders take the per-voxel test itself.
        """
        target = _DenseTarget(grid)
        _voxelize(scene, grid, target)
        occ = target.occupied
        return cls(grid=grid, occupied=occ)

    def distance_field(self) -> np.ndarray:
        """Signed distance (m) at voxel centres to the boundary of the occupied region.

        Centre-to-centre Euclidean distance transforms, shifted by half a voxel so the zero level
        lies on voxel faces; negative inside obstacles.
        """
        h = self.grid.size
        if not self.occupied.any():
            return np.full(self.grid.shape, 1e6, np.float32)
        outside = ndimage.distance_transform_edt(~self.occupied) * h
        inside = ndimage.distance_transform_edt(self.occupied) * h
        return np.where(self.occupied, -(inside - h / 2), outside - h / 2).astype(np.float32)


@dataclass(frozen=True)
class PackedOccupancy:
    """An occupancy grid as its non-empty 4^3-voxel blocks of the world lattice (8 cm at 2 cm voxels).

    Block g spans world voxels keys[g] * 4 + [0, 4)^3 (world voxel n: [n, n + 1) * size); bit
    i*16 + j*4 + k of codes[g] is its voxel (i, j, k). Voxels outside `grid` are empty. FIRE's local
    grids (`fire.primitives.LocalGrids`) are these blocks.
    """

    grid: VoxelGrid
    keys: np.ndarray  # (G, 3) int64, in C order of the lattice
    codes: np.ndarray  # (G,) uint64, non-zero

    @classmethod
    def from_scene(cls, scene: Scene, grid: VoxelGrid, blocks: tuple | None = None) -> "PackedOccupancy":
        """The blocks of `OccupancyGrid.from_scene(scene, grid)`, written by the voxeliser directly
        (no dense grid, no decomposition); with `blocks` = (lo, hi) lattice indices (3,) only the blocks
        in [lo, hi), each as the whole grid's (the voxeliser clipped to them: a query near one place)."""
        target = _PackedTarget(grid)
        clip = None
        if blocks is not None:  # (plain ints: numpy costs more on three numbers)
            side, s0, n = _PackedTarget.SIDE, target.voxel0, grid.shape
            clip = tuple((min(max(int(b[0]) * side - s0[0], 0), n[0]), min(max(int(b[1]) * side - s0[1], 0), n[1]),
                          min(max(int(b[2]) * side - s0[2], 0), n[2])) for b in blocks)
        _voxelize(scene, grid, target, clip)  # (an error leaves the buffers to the collector, not the pool)
        keys, codes = target.blocks()
        target.release()
        return cls(grid=grid, keys=keys, codes=codes)

    @classmethod
    def near_points(cls, scene: Scene, grid: VoxelGrid, points: np.ndarray, near: float) -> "PackedOccupancy | None":
        """`from_scene` over the blocks whose centre may lie within `near` of one of `points` (N, 3) float32, in
        one kernel launch (`kernels.voxelize.near_blocks_kernel`: the Python of the steps cost more than the
        kernel); None where the voxeliser needs the host (a point cloud, a tilted cylinder, voxels it leaves
        to the per-voxel test): then `from_scene(scene, grid, blocks)`."""
        table = near_blocks_table(scene)
        if table is None or not 0 < len(points) <= _NearBlocks.MAX_POINTS:
            return None
        with _NEAR_LOCK:
            near_run = _NEAR_RUNS.get(grid.key)
            if near_run is None or near_run.capacity < len(table.voxel_rows):
                capacity = max(len(table.voxel_rows), 2 * near_run.capacity if near_run else 64)
                near_run = _NEAR_RUNS[grid.key] = _NearBlocks(grid, capacity)
            blocks = near_run(table.voxel_rows, points, near)
        return None if blocks is None else cls(grid=grid, keys=blocks[0], codes=blocks[1])
