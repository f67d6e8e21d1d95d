"""FIRE's local primitives l = [lw, x_target, x_proj] (seed paper Sec. IV-A).

- Projections Pi(x): world origins of the robot's `projection_links` (Fetch: the 10 arm and gripper
  link frames), from the FK kernel.
- Local workspace decomposition: the 2 cm occupancy grid cut into 4x4x4-voxel local grids (8 cm; an
  octomap's depth-14 nodes of 16, as FLAME), aligned to the world lattice (multiples of 8 cm, like
  octomap keys), non-empty ones only. lw = (b in {0,1}^64, v in R^3): b is stored as a 64-bit code
  with bit i*16 + j*4 + k for local voxel (i, j, k); v is the grid's centre.
- x_proj_p = || v - pi_p(x_target) ||, p = 1..P.
"""

from __future__ import annotations

import threading
import weakref
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from ..device import RecordedLaunch, init_warp, resolve_device
from ..scene import OccupancyGrid, PackedOccupancy

LW_SIDE_VOXELS = 4  # octomap depth 14 of a depth-16 tree: 2^(16-14) voxels per side
NUM_BITS = LW_SIDE_VOXELS ** 3
_BIT_VALUES = np.left_shift(np.uint64(1), np.arange(NUM_BITS, dtype=np.uint64))


@dataclass(frozen=True)
class LocalGrids:
    """The non-empty local occupancy grids of one workspace."""

    keys: np.ndarray  # (G, 3) int64 lattice indices: grid g spans keys[g] * side + [0, side)^3
    codes: np.ndarray  # (G,) uint64 occupancy bits
    side: float  # side length (m)

    def __len__(self) -> int:
        return len(self.codes)

    @property
    def centers(self) -> np.ndarray:
        """(G, 3) float64 grid centres v."""
        return (self.keys + 0.5) * self.side

    @property
    def bits(self) -> np.ndarray:
        return code_bits(self.codes)


def code_bits(codes: np.ndarray) -> np.ndarray:
    """(N,) uint64 codes -> (N, 64) uint8 occupancy bits (bit i*16 + j*4 + k = voxel (i, j, k))."""
    codes = np.asarray(codes, np.uint64)
    return ((codes[:, None] & _BIT_VALUES[None, :]) != 0).astype(np.uint8)


def bits_code(bits: np.ndarray) -> np.ndarray:
    """Inverse of `code_bits`: (N, 64) bits (non-zero = occupied) -> (N,) uint64 codes."""
    bits = np.asarray(bits).reshape(-1, NUM_BITS) != 0
    return np.packbits(bits, axis=1, bitorder="little").view("<u8").ravel().astype(np.uint64)


def decompose(occupancy: OccupancyGrid, side_voxels: int = LW_SIDE_VOXELS) -> LocalGrids:
    """Cut an occupancy grid into the non-empty side_voxels^3 local grids of the world lattice.

    The occupied bounding box (found by reductions, not by listing voxels) is copied into a
    lattice-aligned buffer whose z side is a whole number of bytes and packed flat: a byte is 8 z
    voxels, the k column of two local grids (a nibble each); a grid's 16 nibbles in (i, j) order are
    its little-endian uint64 code (bit i*16 + j*4 + k = voxel (i, j, k)). 3x faster on the MBM
    scenes than listing the occupied voxels and packing a 64-bit row per grid.
    """
    if side_voxels ** 3 != NUM_BITS:
        raise ValueError(f"local grids are {LW_SIDE_VOXELS}^3 voxels (a 64-bit code), not {side_voxels}^3")
    grid = occupancy.grid
    s = side_voxels
    side = s * grid.size
    occ = occupancy.occupied
    yz = np.flatnonzero(np.logical_or.reduce(occ, axis=0))  # (reductions over axis 0 are the fast ones)
    if len(yz) == 0:
        return LocalGrids(np.zeros((0, 3), np.int64), np.zeros(0, np.uint64), side)
    y, z = np.divmod(yz, occ.shape[2])
    lo_yz, hi_yz = (y.min(), z.min()), (y.max() + 1, z.max() + 1)
    slab = np.ascontiguousarray(occ[:, lo_yz[0]:hi_yz[0], lo_yz[1]:hi_yz[1]])
    x = np.flatnonzero(slab.reshape(len(occ), -1).max(axis=1))
    lo = np.array([x[0], *lo_yz], np.int64)
    hi = np.array([x[-1] + 1, *hi_yz], np.int64)
    g0 = np.round(np.asarray(grid.origin) / grid.size).astype(np.int64)  # world index of voxel 0
    first = np.floor_divide(g0 + lo, s)  # lattice index of the first local grid
    nb = -np.floor_divide(-(g0 + hi), s) - first  # local grids per axis
    o = g0 + lo - first * s
    n = hi - lo
    buf = np.zeros((nb[0] * s, nb[1] * s, -(-nb[2] // 2) * 2 * s), bool)
    buf[o[0]:o[0] + n[0], o[1]:o[1] + n[1], o[2]:o[2] + n[2]] = slab[lo[0]:hi[0]]
    octets = np.packbits(buf.reshape(-1), bitorder="little")
    nibbles = np.stack([octets & 0xF, octets >> 4], axis=1).reshape(nb[0] * s, nb[1] * s, -1)[:, :, :nb[2]]
    columns = nibbles.reshape(nb[0], s, nb[1], s, nb[2]).transpose(0, 2, 4, 1, 3).reshape(-1, s * s)
    codes = (columns[:, 0::2] | (columns[:, 1::2] << 4)).view("<u8").ravel()
    nonempty = np.flatnonzero(codes)
    keys = np.stack(np.unravel_index(nonempty, tuple(nb)), axis=1).astype(np.int64) + first
    return LocalGrids(keys=keys, codes=codes[nonempty].astype(np.uint64), side=side)


class ObjectCache:
    """Values derived from objects (an occupancy grid, a checker), kept by the object's identity.

    A weak reference guards each entry (a new object that reuses a collected one's id is not
    mistaken for it); the least recently used go beyond `size`. The objects are taken as unchanged
    while they live (an `OccupancyGrid` is not edited once built). Threads may share one.
    """

    def __init__(self, size: int):
        self.size = size
        self._items: OrderedDict = OrderedDict()
        self._lock = threading.Lock()

    def get(self, obj, make):
        """The value kept for obj, else make(obj) (kept)."""
        key = id(obj)
        with self._lock:
            hit = self._items.get(key)
            if hit is not None and hit[0]() is obj:
                self._items.move_to_end(key)
                return hit[1]
        value = make(obj)
        self.put(obj, value)
        return value

    def put(self, obj, value) -> None:
        """Keep value for obj (replacing what was kept)."""
        with self._lock:
            self._items[id(obj)] = (weakref.ref(obj), value)
            self._items.move_to_end(id(obj))
            while len(self._items) > self.size:
                self._items.popitem(last=False)

    def __len__(self) -> int:
        return len(self._items)


_LOCAL_GRIDS = ObjectCache(64)


def local_grids(occupancy: OccupancyGrid | PackedOccupancy) -> LocalGrids:
    """The workspace's local grids, once per grid object (the retrievals of one workspace share them):
    a packed grid's blocks as they are (`Checker.packed_occupancy`, the fast path), else `decompose`."""
    return _LOCAL_GRIDS.get(occupancy, _local_grids)


def _local_grids(occupancy: OccupancyGrid | PackedOccupancy) -> LocalGrids:
    if isinstance(occupancy, PackedOccupancy):
        return LocalGrids(keys=occupancy.keys, codes=occupancy.codes, side=LW_SIDE_VOXELS * occupancy.grid.size)
    return decompose(occupancy)


class Projector:
    """Batched FIRE projections Pi(q) -> (B, P, 3) with the FK kernel of a checker's robot.

    Its arrays are kept and the launch recorded, grown to the largest batch so far: a retrieval's two
    targets cost one replayed launch. Calls from several threads take turns.
    """

    def __init__(self, checker):
        self._setup(checker.robot, checker.robot_arrays, checker.device)

    @classmethod
    def for_robot(cls, robot, device: str) -> "Projector":
        """One with its own upload of the robot's tables, for every checker of that robot."""
        from ..upload import put_robot

        projector = cls.__new__(cls)
        projector._setup(robot, put_robot(robot, device), device)
        return projector

    def _setup(self, robot, robot_arrays, device: str) -> None:
        self.wp = wp = init_warp()
        from ..kernels import primitives as kp

        self._kp = kp
        self.device = device
        if not robot.projection_links:
            raise ValueError(f"robot {robot.name!r} defines no projection links")
        self.links = tuple(robot.projection_links)
        index = np.array([robot.link_names.index(n) for n in self.links], np.int32)
        self._robot_arrays = robot_arrays
        self._links = wp.array(index, dtype=wp.int32, device=self.device)
        self._num_links = len(robot.link_names)
        self.dof = robot.dof
        self._capacity = 0
        self._lock = threading.Lock()

    @property
    def num_projections(self) -> int:
        return len(self.links)

    @property
    def arrays(self) -> tuple:
        """(the robot's uploaded tables, the projection links' indices, the number of links): what
        `kernels.primitives.projection_points_kernel` and `goal_blocks_kernel` read of the robot."""
        return self._robot_arrays, self._links, self._num_links

    def _grow(self, batch: int) -> None:
        wp = self.wp
        self._capacity = max(batch, 2 * self._capacity)
        rows = self._capacity if self.device.startswith("cuda") else 1  # the CPU runs its threads in turn
        io = {"q": wp.empty((self._capacity, self.dof), dtype=float, device=self.device),
              "out": wp.empty((self._capacity, self.num_projections), dtype=wp.vec3, device=self.device)}
        pose = wp.empty((rows, self._num_links), dtype=wp.transform, device=self.device)
        self._launch = RecordedLaunch(wp.launch(self._kp.projection_points_kernel, dim=self._capacity,
                                                inputs=[self._robot_arrays, self._links, io["q"], pose],
                                                outputs=[io["out"]], device=self.device, record_cmd=True),
                                      io, self._capacity, self.device, self._capacity)

    def __call__(self, q) -> np.ndarray:
        q = np.asarray(q, np.float32).reshape(-1, self.dof)
        if len(q) == 0:
            return np.zeros((0, self.num_projections, 3))
        with self._lock:
            if len(q) > self._capacity:
                self._grow(len(q))
            self._launch.put("q", q)
            self._launch.resize(len(q))
            self._launch.launch()
            return self._launch.get("out", len(q)).astype(np.float64)


def contains(centers, points, side: float, device: str | None = None) -> np.ndarray:
    """CONTAINS over (grids x waypoints x projections): (G, W, P) bool.

    Grid g holds point (w, p) when centers[g] - side/2 <= points[w, p] < centers[g] + side/2.
    """
    wp = init_warp()
    from ..kernels import primitives as kp

    device = resolve_device(device)
    centers = np.asarray(centers, np.float32).reshape(-1, 3)
    points = np.asarray(points, np.float32)
    shape = (len(centers), points.shape[0], points.shape[1])
    if min(shape) == 0:
        return np.zeros(shape, bool)
    out = wp.empty(shape, dtype=wp.int8, device=device)
    wp.launch(kp.contains_kernel, dim=shape,
              inputs=[wp.array(centers, dtype=wp.vec3, device=device), float(side / 2),
                      wp.array(points, dtype=wp.vec3, device=device)],
              outputs=[out], device=device)
    return out.numpy().astype(bool)


def x_proj(centers, target_points, target_index=None) -> np.ndarray:
    """(N, P): || centers[i] - target_points[target_index[i], p] || (one target when index is None).

    In float32, as the encoder reads it; numpy on the host (a few thousand distances per problem: a
    Warp launch and its array copies cost more than the arithmetic).
    """
    centers = np.asarray(centers, np.float32).reshape(-1, 3)
    target_points = np.asarray(target_points, np.float32).reshape(-1, np.shape(target_points)[-2], 3)
    index = np.zeros(len(centers), np.intp) if target_index is None else np.asarray(target_index, np.intp)
    d = centers[:, None, :] - target_points[index]
    return np.sqrt(np.einsum("npk,npk->np", d, d)).astype(np.float64)


def primitive_features(codes, centers, x_target, x_proj_values) -> np.ndarray:
    """Encoder input rows [b (64), v (3), x_target (D), x_proj (P)] as float32."""
    return np.concatenate([code_bits(codes).astype(np.float32), np.asarray(centers, np.float32),
                           np.asarray(x_target, np.float32), np.asarray(x_proj_values, np.float32)], axis=1)
