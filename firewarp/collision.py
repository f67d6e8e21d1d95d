"""Batched collision checking of robot configurations and edges with Warp kernels.

`Checker` uploads a `RobotModel` and a `Scene` once and answers batched queries; every call is one
kernel launch, so callers should batch (a launch costs 10-25 us on the CPU, a state ~1 us).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from .device import RecordedLaunch, init_warp, resolve_device
from .robot import RobotModel
from .scene import OccupancyGrid, PackedOccupancy, Scene, VoxelGrid, workspace_bounds
from .upload import BACKEND_CODES, moving_links, put_robot, put_scenes

BACKENDS = tuple(BACKEND_CODES)
DEFAULT_EDGE_RESOLUTION = 1.0 / 32.0  # joint-space distance between checked configurations (VAMP's)
# The 26 unit directions to a cube's faces, edges and corners (`Checker.blocked_directions`).
LATTICE_DIRECTIONS = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)
                               if (i, j, k) != (0, 0, 0)], np.float64)
LATTICE_DIRECTIONS /= np.linalg.norm(LATTICE_DIRECTIONS, axis=1, keepdims=True)


@dataclass(frozen=True)
class CheckerConfig:
    backend: str = "primitives"
    edge_resolution: float = DEFAULT_EDGE_RESOLUTION
    # Safety margin (m) of the voxel backend: covers the error of trilinearly interpolating a
    # centre-sampled distance field (at most (sqrt(3)-1)/2 voxel near occupied corners).
    voxel_margin: float = 0.008
    # CPU only: check 8 configurations per SIMD block (kernels/simd_collide.inc) instead of one at a
    # time in Warp's scalar code; same tests, same results (edges 6.2x, random states 2.9x faster).
    simd: bool = True


class Checker:
    """Validity of states and edges for one robot in one scene, on one device."""

    def __init__(self, robot: RobotModel, scene: Scene, backend: str = "primitives",
                 device: str | None = None, config: CheckerConfig | None = None):
        if backend not in BACKENDS:
            raise ValueError(f"unknown collision backend {backend!r}; choose from {', '.join(BACKENDS)}")
        if backend == "primitives" and scene.is_point_cloud:
            raise ValueError("a point-cloud scene has no primitives; use backend 'voxels'")
        self.wp = wp = init_warp()
        from .kernels import collide, fk

        self._collide, self._fk = collide, fk
        self.robot, self.scene = robot, scene
        self.config = config or CheckerConfig(backend=backend)
        self.backend = backend
        self.device = resolve_device(device)
        self.grid = VoxelGrid.covering(*workspace_bounds(robot))
        self.grid.key  # (made now, not in a query: the voxelisers find their kept layouts by it)
        self._occupancy: OccupancyGrid | None = None
        self._packed: PackedOccupancy | None = None
        self._scratch: dict[str, object] = {}
        self._reports_lock = threading.Lock()  # the sphere reports' and FK's recorded launches
        self._moving = moving_links(robot)
        self._robot_arrays = put_robot(robot, self.device)
        fields = [self.occupancy.distance_field()] if backend == "voxels" else None
        self._env_arrays = put_scenes([scene], self.device, backend, grid=self.grid, fields=fields,
                                      voxel_margin=self.config.voxel_margin, simd=self.config.simd)
        self.static_collisions = self._static_collisions()
        wp.load_module(collide, device=self.device)

    # ------------------------------------------------------------------ set-up
    @property
    def robot_arrays(self):
        """The robot's kernel tables (`kernels.types.RobotArrays`) on this checker's device."""
        return self._robot_arrays

    @property
    def env_arrays(self):
        """The scene's kernel tables (`kernels.types.EnvArrays`) on this checker's device."""
        return self._env_arrays

    @property
    def occupancy(self) -> OccupancyGrid:
        """The scene's 2 cm occupancy grid over the robot's workspace (built on first use)."""
        if self._occupancy is None:
            self._occupancy = OccupancyGrid.from_scene(self.scene, self.grid)
        return self._occupancy

    @property
    def packed_occupancy_if_built(self) -> PackedOccupancy | None:
        """`packed_occupancy` if something has built it already, else None (nothing is built here)."""
        return self._packed

    @property
    def packed_occupancy(self) -> PackedOccupancy:
        """The same grid as its non-empty 4^3-voxel blocks (FIRE's local grids), voxelised directly
        (built on first use; no dense grid)."""
        if self._packed is None:
            self._packed = PackedOccupancy.from_scene(self.scene, self.grid)
        return self._packed

    def _static_collisions(self) -> list[str]:
        """Spheres of links that never move (base, fixed torso) are tested once, here."""
        r = self.robot
        frames = r._link_frames_at(np.zeros(r.dof))
        static = ~self._moving[r.sphere_link]
        if not static.any():
            return []
        centers = np.einsum("sij,sj->si", frames[r.sphere_link[static]],
                            np.c_[r.sphere_center[static], np.ones(static.sum())])[:, :3]
        radii, links = r.sphere_radius[static], r.sphere_link[static]
        hits = set()
        if self.backend == "voxels":
            dist = self._field_distance_host(centers)
            for s in np.flatnonzero(dist <= radii):
                hits.add(f"{r.link_names[links[s]]}-occupied voxels")
        else:
            for prim in self.scene.primitives:
                for s in np.flatnonzero(prim.signed_distance(centers) <= radii):
                    hits.add(f"{r.link_names[links[s]]}-{prim.name}")
        return sorted(hits)

    def _field_distance_host(self, points: np.ndarray) -> np.ndarray:
        from scipy.ndimage import map_coordinates

        g = (points - (self.grid.origin + self.grid.size / 2)) / self.grid.size
        return map_coordinates(self.occupancy.distance_field(), g.T, order=1, mode="nearest") - self.config.voxel_margin

    # ------------------------------------------------------------------ queries
    def _scratch_array(self, key: str, shape: tuple, dtype):
        """Per-thread scratch rows; the CPU runs threads one after another, so one row serves all."""
        rows = shape[0] if self.device.startswith("cuda") else 1
        arr = self._scratch.get(key)
        if arr is None or arr.shape[0] < rows:
            arr = self.wp.empty((rows,) + shape[1:], dtype=dtype, device=self.device)
            self._scratch[key] = arr
        return arr

    def _batch(self, q) -> np.ndarray:
        q = np.asarray(q, np.float32)
        if q.ndim == 1:
            q = q[None]
        if q.ndim != 2 or q.shape[1] != self.robot.dof:
            raise ValueError(f"expected states of shape (B, {self.robot.dof}), got {q.shape}")
        return q

    def _link_pose_scratch(self, batch: int):
        return self._scratch_array("link_pose", (batch, len(self.robot.link_names)), self.wp.transform)

    def _sphere_scratch(self, batch: int):
        columns = self.robot.num_spheres + len(self.robot.link_names)
        return self._scratch_array("sphere_world", (batch, columns), self.wp.vec3)

    def recorded_launch(self, name: str, kernel, batch: int, columns: dict[str, tuple], params, threads=None):
        """A recorded launch over preallocated arrays (capacity >= batch), re-used across calls.

        Packing a launch's struct arguments costs more than checking a few states, so small
        queries (OMPL's one state or one edge at a time) re-launch a recorded command instead.
        `params(io, capacity)` lists the kernel's arguments; `threads(batch)` the launch size (default
        one thread per row). Other modules add their kernels over this checker's tables this way
        (the path shortcutter). Returns the `RecordedLaunch` (put, launch, get).
        """
        threads = threads or (lambda n: n)
        cached = self._scratch.get(("launch", name))
        if cached is None or cached.capacity < batch:
            capacity = 1 << max(0, int(batch - 1).bit_length())
            io = {key: self.wp.zeros((capacity,) + shape, dtype=dtype, device=self.device)
                  for key, (shape, dtype) in columns.items()}
            launch = self.wp.launch(kernel, dim=threads(capacity), inputs=params(io, capacity), device=self.device,
                                    record_cmd=True)
            cached = self._scratch[("launch", name)] = RecordedLaunch(launch, io, capacity, self.device,
                                                                      threads(capacity))
        cached.resize(threads(batch))
        return cached

    def _states_run(self, batch: int, name: str = "states") -> RecordedLaunch:
        columns = {"q": ((self.robot.dof,), float), "out": ((), self.wp.int32)}
        if self.simd:
            # One thread per block of 8 rows; rows past the batch in the last block are never read.
            return self.recorded_launch(name + "-simd", self._collide.valid_states_simd_kernel, batch, columns,
                                        lambda io, n: [self._robot_arrays, self._env_arrays, io["q"], io["out"]],
                                        threads=lambda n: (n + 7) // 8)
        return self.recorded_launch(
            name, self._collide.valid_states_kernel, batch, columns,
            lambda io, n: [self._robot_arrays, self._env_arrays, io["q"], self._link_pose_scratch(n),
                           self._sphere_scratch(n), io["out"]])

    def _edges_run(self, batch: int, name: str = "edges") -> RecordedLaunch:
        wp, dof = self.wp, self.robot.dof
        return self.recorded_launch(
            name, self._collide.valid_edges_kernel, batch,
            {"a": ((dof,), float), "b": ((dof,), float), "steps": ((), wp.int32),
             "checks": ((), wp.int32), "out": ((), wp.int32)},
            lambda io, n: [self._robot_arrays, self._env_arrays, io["a"], io["b"], io["steps"],
                           self._scratch_array("edge_q", (n, dof), float), self._link_pose_scratch(n),
                           self._sphere_scratch(n), io["checks"], io["out"]])

    def valid_states(self, q) -> np.ndarray:
        """bool (B,): inside the joint limits, free of self- and environment collision."""
        q = self._batch(q)
        if self.static_collisions or len(q) == 0:
            return np.zeros(len(q), bool)
        run = self._states_run(len(q))
        run.put("q", q)
        run.launch()
        return run.get("out", len(q)).astype(bool)

    def one_at_a_time(self) -> "SingleQueries":
        """State/edge checks for callers that ask one query at a time (OMPL's callbacks)."""
        return SingleQueries(self)

    @property
    def simd(self) -> bool:
        """Whether checks run in the CPU SIMD path (see `CheckerConfig.simd`)."""
        c = self._collide
        return (bool(self._env_arrays.native) and self.robot.num_spheres <= c.SIMD_MAX_SPHERES
                and len(self.robot.link_names) <= c.SIMD_MAX_LINKS and self.robot.dof <= c.SIMD_MAX_DOF)

    def edge_steps(self, a: np.ndarray, b: np.ndarray, resolution: float | None = None) -> np.ndarray:
        resolution = resolution or self.config.edge_resolution
        return np.maximum(1, np.ceil(np.linalg.norm(b - a, axis=-1) / resolution)).astype(np.int32)

    def workspace_steps(self, a: np.ndarray, b: np.ndarray, max_motion: float = 0.01) -> np.ndarray:
        """Steps such that no sphere centre moves more than `max_motion` (m) between checks."""
        motion = np.abs(np.asarray(b, np.float64) - np.asarray(a, np.float64)) @ self.robot.lever_arms()
        return np.maximum(1, np.ceil(motion / max_motion)).astype(np.int32)

    def valid_edges(self, a, b, resolution: float | None = None, steps: np.ndarray | None = None) -> np.ndarray:
        """bool (B,): every configuration at `resolution` spacing along each straight edge is valid.

        `steps` (B,) overrides the spacing: edge i is checked at steps[i] + 1 configurations.
        """
        a, b = self._batch(a), self._batch(b)
        if a.shape != b.shape:
            raise ValueError(f"edge endpoints differ in shape: {a.shape} vs {b.shape}")
        if self.static_collisions or len(a) == 0:
            return np.zeros(len(a), bool)
        run = self._edges_run(len(a))
        run.put("a", a)
        run.put("b", b)
        if steps is None:
            steps = self.edge_steps(a.astype(np.float64), b.astype(np.float64), resolution)
        run.put("steps", np.asarray(steps, np.int32))
        run.launch()
        return run.get("out", len(a)).astype(bool)

    def _report(self, name: str, kernel, q: np.ndarray, columns: dict, params, outputs: tuple) -> tuple:
        """A diagnostic launch over the rows of q (recorded; under the checker's lock, since a retrieval
        worker may run FK while the planner's thread explains a state) -> copies of its `outputs` columns."""
        with self._reports_lock:
            run = self.recorded_launch(name, kernel, len(q), columns, params)
            run.put("q", q)
            run.launch()
            return tuple(run.get(key, len(q)).copy() for key in outputs)

    def _sphere_report(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per sphere of each row of q: clearance (m) and nearest primitive."""
        wp, r = self.wp, self.robot
        links, spheres = len(r.link_names), r.num_spheres
        columns = {"q": ((r.dof,), float), "pose": ((links,), wp.transform), "sphere": ((spheres + links,), wp.vec3),
                   "clearance": ((spheres,), float), "nearest": ((spheres,), wp.int32)}
        return self._report("sphere-report", self._collide.sphere_report_kernel, q, columns,
                            lambda io, c: [self._robot_arrays, self._env_arrays, io["q"], io["pose"], io["sphere"],
                                           io["clearance"], io["nearest"]], ("clearance", "nearest"))

    def _forward_kinematics(self, q, what: str) -> np.ndarray:
        """Each row of q's link poses (`what` = "pose") or sphere centres ("center")."""
        wp, r = self.wp, self.robot
        columns = {"q": ((r.dof,), float), "pose": ((len(r.link_names),), wp.transform),
                   "center": ((r.num_spheres,), wp.vec3)}
        return self._report("sphere-centers", self._fk.sphere_centers_kernel, self._batch(q), columns,
                            lambda io, c: [self._robot_arrays, io["q"], io["pose"], io["center"]], (what,))[0]

    def sphere_centers(self, q) -> np.ndarray:
        """(B, S, 3) world centres of the robot's spheres."""
        return self._forward_kinematics(q, "center")

    def link_poses(self, q) -> np.ndarray:
        """(B, L, 7) world poses (position, quaternion xyzw) of every link."""
        return self._forward_kinematics(q, "pose")

    def clearance(self, q) -> np.ndarray:
        """float (B,): smallest environment clearance over all spheres (m; < 0 = penetration)."""
        clearance, _ = self._sphere_report(self._batch(q))
        return clearance.min(axis=1)

    def blocked_directions(self, q, link: str, reach: float) -> int:
        """How many of the 26 lattice directions (a cube's faces, edges and corners) from `link`'s origin
        at configuration q meet an obstacle within `reach` m: how enclosed the link is there (a gripper
        in a shelf bin ~21-24, above a table ~15-19). Exact rays against primitives; against the occupied
        voxels (marched at half a voxel) with the voxel backend."""
        if link not in self.robot.link_names:
            raise ValueError(f"unknown link {link!r}; the robot's links: {', '.join(self.robot.link_names)}")
        q = self._batch(q)[:1]
        index = self.robot.link_names.index(link)
        if self.backend != "primitives":
            origin = self.link_poses(q)[0, index, :3]
            steps = np.arange(1, int(np.ceil(2 * reach / self.grid.size)) + 1) * (self.grid.size / 2)
            steps = np.minimum(steps, reach)
            cells = np.floor((origin + LATTICE_DIRECTIONS[:, None, :] * steps[:, None] - self.grid.origin)
                             / self.grid.size).astype(np.int64)
            own = np.floor((origin - self.grid.origin) / self.grid.size).astype(np.int64)
            inside = np.all((cells >= 0) & (cells < self.grid.shape), axis=-1) & np.any(cells != own, axis=-1)
            hit = np.zeros(cells.shape[:2], bool)  # (the origin's own voxel is left out: it may touch an obstacle)
            hit[inside] = self.occupancy.occupied[tuple(cells[inside].T)]
            return int(hit.any(axis=1).sum())
        run = self._blocked_directions_run()
        run.set(link=index, reach=float(reach))
        run.put("q", q)
        run.launch()
        return int(run.get("count", 1)[0])

    def prepare_blocked_directions(self) -> None:
        """Make what `blocked_directions` reads (its recorded launch, ~0.15 ms; the voxel backend's grid
        exists already): a caller timing queries calls this first, as a planner's set-up records its launches."""
        if self.backend == "primitives":
            self._blocked_directions_run()

    def _blocked_directions_run(self) -> RecordedLaunch:
        """`blocked_directions`' recorded launch (primitives backend), made on first use."""
        kept = self._scratch.get(("launch", "blocked-directions"))  # (`recorded_launch`'s key: a query skips
        if kept is not None:  # building its arguments, ~15 us)
            return kept
        from .kernels import raycast  # (imported on first use: most checkers never cast a ray)

        wp = self.wp
        if "directions" not in self._scratch:
            self._scratch["directions"] = wp.array(LATTICE_DIRECTIONS.astype(np.float32), dtype=wp.vec3,
                                                   device=self.device)
        directions = self._scratch["directions"]
        return self.recorded_launch(
            "blocked-directions", raycast.blocked_directions_kernel, 1,
            {"q": ((self.robot.dof,), float), "pose": ((len(self.robot.link_names),), wp.transform),
             "count": ((), wp.int32)},
            lambda io, n: [self._robot_arrays, self._env_arrays, io["q"], 0, 0.0, directions, io["pose"],
                           io["count"]],
            threads=lambda n: 1)

    def explain(self, q) -> list[str]:
        """Why a single state is invalid (joint limits, obstacle contacts, self-contacts)."""
        r = self.robot
        q = self._batch(q)[:1]
        lower, upper = r.lower.astype(np.float32), r.upper.astype(np.float32)  # as the kernel sees them
        reasons = [f"limit: {r.joint_names[j]}" for j in range(r.dof) if not (lower[j] <= q[0, j] <= upper[j])]
        reasons += self.static_collisions
        clearance, nearest = self._sphere_report(q)
        for s in np.flatnonzero((clearance[0] <= 0) & self._moving[r.sphere_link]):
            obstacle = "occupied voxels" if self.backend == "voxels" else self.scene.primitives[nearest[0, s]].name
            reasons.append(f"{r.link_names[r.sphere_link[s]]}-{obstacle}")
        centers = self.sphere_centers(q)[0]
        sa, sb = r.self_pairs[:, 0], r.self_pairs[:, 1]
        touching = np.linalg.norm(centers[sa] - centers[sb], axis=1) < r.sphere_radius[sa] + r.sphere_radius[sb]
        for a, b in np.unique(r.sphere_link[r.self_pairs[touching]], axis=0):
            reasons.append(f"self: {r.link_names[a]}-{r.link_names[b]}")
        return list(dict.fromkeys(reasons))


class SingleQueries:
    """One state or one edge per call, for callers that cannot batch (OMPL's C++ loop calling Python).

    Each query writes into the preallocated arrays of a recorded one-thread launch and re-launches it,
    so a call costs the launch (~10 us on the CPU) and the check itself, without the argument
    conversion and packing of `Checker.valid_states` / `valid_edges`.
    """

    def __init__(self, checker: Checker):
        self._blocked = bool(checker.static_collisions)
        self._state, self._edge = checker._states_run(1, "one-state"), checker._edges_run(1, "one-edge")

    def state(self, q) -> bool:
        if self._blocked:
            return False
        run = self._state
        run.put("q", [q])
        run.launch()
        return bool(run.get("out", 1)[0])

    def edge(self, a, b, steps: int) -> bool:
        """Edge a -> b checked at `steps` + 1 evenly spaced configurations (both endpoints)."""
        if self._blocked:
            return False
        run = self._edge
        run.put("a", [a])
        run.put("b", [b])
        run.put("steps", [max(1, int(steps))])
        run.launch()
        return bool(run.get("out", 1)[0])
