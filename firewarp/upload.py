"""Host uploads of the kernels' tables: a robot (`RobotArrays`), scenes (`EnvArrays`) and samplers
(`SamplerArrays`), the structs of `kernels/types.py`.

Every table the kernels read about the robot, the obstacles or the sampling distribution is built
here; callers keep the returned struct and pass it to their launches.
"""

from __future__ import annotations

import os
import threading
import warnings
import weakref

import numpy as np
from scipy.spatial.transform import Rotation

from .device import init_warp
from .kernels import types
from .kernels.collide import SIMD_MAX_DOF
from .robot import RobotModel
from .scene import OccupancyGrid, Scene, VoxelGrid

BACKEND_CODES = {"primitives": types.BACKEND_PRIMITIVES, "voxels": types.BACKEND_VOXELS}


def _transforms(mats: np.ndarray) -> np.ndarray:
    """(N,4,4) -> (N,7) Warp transforms (position, quaternion xyzw)."""
    return np.concatenate([mats[:, :3, 3], Rotation.from_matrix(mats[:, :3, :3]).as_quat()], axis=1)


def moving_links(robot: RobotModel) -> np.ndarray:
    """bool per link: moved by a joint of the planning group (itself or an ancestor)."""
    moving = np.zeros(len(robot.link_names), bool)
    for i in range(len(robot.link_names)):
        p = robot.link_parent[i]
        moving[i] = robot.link_q_index[i] >= 0 or (p >= 0 and moving[p])
    return moving


_ROBOTS: dict = {}  # (id(robot), device) -> (weak reference to the robot, its RobotArrays)
_ROBOTS_LOCK = threading.Lock()


def put_robot(robot: RobotModel, device: str):
    """The robot's kernel tables (`RobotArrays`): kinematics, spheres sorted by link, per-link
    bounding spheres, self-collision link pairs and the links tested against obstacles.

    Made once per robot and device and shared (the kernels only read them): a checker per scene then
    costs the scene's upload alone (the robot's took ~4.6 ms, half a checker's set-up)."""
    key = (id(robot), str(device))
    with _ROBOTS_LOCK:
        kept = _ROBOTS.get(key)
        if kept is not None and kept[0]() is robot:
            return kept[1]
        arrays = _robot_arrays(robot, device)
        for k in [k for k, (ref, _) in _ROBOTS.items() if ref() is None]:  # (robots since collected)
            del _ROBOTS[k]
        _ROBOTS[key] = (weakref.ref(robot), arrays)
        return arrays


def _robot_arrays(robot: RobotModel, device: str):
    """`put_robot`'s tables, made anew."""
    wp = init_warp()
    r, n = robot, len(robot.link_names)
    moving = moving_links(r)
    start = np.searchsorted(r.sphere_link, np.arange(n + 1)).astype(np.int32)
    bound_c, bound_r = np.zeros((n, 3)), np.zeros(n)
    for l in range(n):
        c, rad = r.sphere_center[start[l]:start[l + 1]], r.sphere_radius[start[l]:start[l + 1]]
        if len(c):
            bound_c[l] = (c.min(0) + c.max(0)) / 2
            bound_r[l] = (np.linalg.norm(c - bound_c[l], axis=1) + rad).max()
    link_pairs = np.unique(r.sphere_link[r.self_pairs], axis=0) if len(r.self_pairs) else np.zeros((0, 2), int)
    env_links = [l for l in reversed(range(n)) if moving[l] and start[l + 1] > start[l]]
    arr = lambda values, dtype: wp.array(values, dtype=dtype, device=device)  # noqa: E731
    a = types.RobotArrays()
    a.link_parent, a.link_joint_type = arr(r.link_parent, wp.int32), arr(r.link_joint_type, wp.int32)
    norm = np.linalg.norm(r.link_axis, axis=1, keepdims=True)
    axis = np.divide(r.link_axis, norm, out=np.zeros_like(r.link_axis), where=norm > 0)
    on_coordinate_axis = np.count_nonzero(axis, axis=1) == 1
    a.link_origin, a.link_axis = arr(_transforms(r.link_origin), wp.transform), arr(axis, wp.vec3)
    a.link_origin_rot = arr(r.link_origin[:, :3, :3].astype(np.float32), wp.mat33)
    has_geometry = start[1:] > start[:-1]
    for l in reversed(range(n)):  # children come after their parents
        if has_geometry[l] and r.link_parent[l] >= 0:
            has_geometry[r.link_parent[l]] = True
    a.link_has_geometry = arr(has_geometry.astype(np.int32), wp.int32)
    a.link_axis_index = arr(np.where(on_coordinate_axis, np.argmax(np.abs(axis), axis=1), -1).astype(np.int32),
                            wp.int32)
    a.link_q_index, a.link_sphere_start = arr(r.link_q_index, wp.int32), arr(start, wp.int32)
    a.link_bound_center, a.link_bound_radius = arr(bound_c, wp.vec3), arr(bound_r, float)
    a.sphere_center, a.sphere_radius = arr(r.sphere_center, wp.vec3), arr(r.sphere_radius, float)
    a.self_link_a = arr(link_pairs[:, 0].astype(np.int32), wp.int32)
    a.self_link_b = arr(link_pairs[:, 1].astype(np.int32), wp.int32)
    a.env_links = arr(np.asarray(env_links, np.int32), wp.int32)
    a.lower, a.upper = arr(r.lower, float), arr(r.upper, float)
    a.num_links, a.dof = n, r.dof
    a.simd_fk = _simd_fk_address(a) if str(device) == "cpu" and os.environ.get("FIREWARP_SIMD_FK", "1") != "0" else 0
    return a


def _simd_fk_address(arrays) -> int:
    """Address of the robot's generated SIMD forward kinematics (`kernels.specialize.simd_fk_source`;
    its module stays loaded for the process), or 0 where the generator does not take the robot."""
    from .generated import import_generated
    from .kernels import specialize

    tables = specialize.tables_from_arrays(arrays)
    source = specialize.simd_fk_source(tables)
    if source is None:
        return 0
    wp = init_warp()
    try:
        module = import_generated(f"robot_{tables.digest()}_simd_fk", lambda: source)
    except OSError as error:  # (a read-only kernel cache: the table loop gives the same answers)
        warnings.warn(f"firewarp: the robot's generated forward kinematics could not be written ({error}); "
                      "the CPU checks use the table loop", RuntimeWarning, stacklevel=2)
        return 0
    address = wp.zeros(1, dtype=wp.uint64, device="cpu")
    wp.launch(module.simd_fk_address_kernel, dim=1, outputs=[address], device="cpu")
    return int(address.numpy()[0])


def _primitive_table(scenes: list[Scene]) -> tuple[np.ndarray, ...]:
    """Kernel tables of the scenes' primitives, in order: codes, world->local 4x4, size parameters,
    bounding spheres (centres, radii), world bounding boxes' half extents (from each scene's `primitive_table`)."""
    tables = [scene.primitive_table() for scene in scenes]
    cat = lambda name, shape: np.concatenate([getattr(t, name) for t in tables]) if tables else np.zeros(shape)  # noqa: E731
    rot, position, codes = cat("rotation", (0, 3, 3)), cat("position", (0, 3)), cat("code", (0,)).astype(np.int32)
    mats = np.tile(np.eye(4), (len(codes), 1, 1))
    mats[:, :3, :3] = rot.transpose(0, 2, 1)
    mats[:, :3, 3] = -np.einsum("nji,nj->ni", rot, position)
    return codes, mats, cat("size", (0, 3)), position, cat("bound_radius", (0,)), cat("aabb_half", (0, 3))


def put_scenes(scenes: list[Scene], device: str, backend: str = "primitives", grid: VoxelGrid | None = None,
               fields: list | None = None, voxel_margin: float = 0.0, simd: bool = True):
    """The `EnvArrays` of several scenes at once (environment e = scenes[e]).

    The voxel backend reads each scene's distance field over `grid` (`fields[e]`, computed from the
    scene where not given) less `voxel_margin`. `simd` selects the CPU SIMD checks (ignored on CUDA
    devices, which always run Warp's code).
    """
    if backend not in BACKEND_CODES:
        raise ValueError(f"unknown collision backend {backend!r}; choose from {', '.join(BACKEND_CODES)}")
    if backend == "voxels" and grid is None:
        raise ValueError("the voxel backend needs the grid its distance fields are sampled on")
    if fields is not None and len(fields) != len(scenes):
        raise ValueError(f"{len(scenes)} scenes but {len(fields)} distance fields")
    wp = init_warp()
    e = types.EnvArrays()
    e.backend = BACKEND_CODES[backend]
    e.native = int(bool(simd) and str(device) == "cpu" and os.environ.get("FIREWARP_SIMD", "1") != "0")
    start = np.cumsum([0] + [len(scene.primitives) for scene in scenes]).astype(np.int32)
    codes, mats, size, centers, radii, boxes = _primitive_table(scenes)
    pad = max(len(codes), 1) - len(codes)  # Warp arrays must not be empty
    e.prim_start = wp.array(start, dtype=wp.int32, device=device)
    e.prim_type = wp.array(np.r_[codes, np.zeros(pad, np.int32)], dtype=wp.int32, device=device)
    e.prim_world_to_local = wp.array(_transforms(np.concatenate([mats, np.tile(np.eye(4), (pad, 1, 1))])),
                                     dtype=wp.transform, device=device)
    e.prim_rot = wp.array(np.concatenate([mats[:, :3, :3], np.tile(np.eye(3), (pad, 1, 1))]).astype(np.float32),
                          dtype=wp.mat33, device=device)
    e.prim_size = wp.array(np.r_[size, np.zeros((pad, 3))], dtype=wp.vec3, device=device)
    e.prim_bound_center = wp.array(np.r_[centers, np.zeros((pad, 3))], dtype=wp.vec3, device=device)
    e.prim_bound_radius = wp.array(np.r_[radii, np.zeros(pad)], dtype=float, device=device)
    # (+0.1 mm: a cull never decides a float32 contact the exact tests would find)
    e.prim_bound_half = wp.array(np.r_[boxes + 1e-4, np.zeros((pad, 3))], dtype=wp.vec3, device=device)
    env_center, env_half = np.zeros((len(scenes), 3)), np.full((len(scenes), 3), -1e6)  # (none: near no link)
    for i, (a, b) in enumerate(zip(start[:-1], start[1:])):
        if b > a:
            lo, hi = (centers[a:b] - boxes[a:b]).min(0), (centers[a:b] + boxes[a:b]).max(0)
            env_center[i], env_half[i] = (lo + hi) / 2, (hi - lo) / 2 + 1e-4
    e.env_bound_center = wp.array(np.r_[env_center, np.zeros((1, 3))], dtype=wp.vec3, device=device)
    e.env_bound_half = wp.array(np.r_[env_half, np.zeros((1, 3))], dtype=wp.vec3, device=device)
    if backend == "voxels":
        if fields is None:
            fields = [OccupancyGrid.from_scene(scene, grid).distance_field() for scene in scenes]
        stacked = np.stack(fields).astype(np.float32)
        e.field_margin = voxel_margin
    else:
        stacked = np.full((1, 2, 2, 2), 1e6, np.float32)  # never read
        e.field_margin = 0.0
    e.field = wp.array(stacked, dtype=float, device=device)
    if grid is not None:
        e.field_origin = wp.vec3(*(grid.origin + grid.size / 2))
        e.field_inv_voxel = 1.0 / grid.size
    return e


def check_width(sampler, dof: int) -> None:
    """A GMM's centres must have one value per joint of the planning group (the kernels read `dof`)."""
    if not sampler.is_uniform and sampler.centers.shape[1] != dof:
        raise ValueError(f"sampler {sampler.name!r} has {sampler.centers.shape[1]}-joint centres; the robot "
                         f"plans {dof} joints (an experience database of another robot or group?)")


def put_samplers(samplers: list, dof: int, device: str, simd: bool = False, capacity: int = 0):
    """The `SamplerArrays` of several environments (environment e uses samplers[e], each a
    `planning.samplers.Sampler`: centres, sigma^2, lambda).

    sigma^2, lambda and the wide share are per launch, so all samplers of a batch must share them; a batch of uniform
    samplers takes the first one's (unused until a mixture is written in place: a planner started
    uniformly with the mixture it will receive swaps in microseconds). `simd` (CPU
    only: the collision arrays' `native` flag) adds the centres' column layout for SIMD scans.
    `capacity`: rows allocated for centres at least (room for later samplers written in place).
    """
    wp = init_warp()
    arrays = types.SamplerArrays()
    mixtures = [s for s in samplers if not s.is_uniform]
    for s in mixtures:
        check_width(s, dof)
    if len({(s.sigma2, s.mix, s.wide) for s in mixtures}) > 1:
        raise ValueError("samplers planned in one batch must share sigma2, mix and wide")
    centers = [s.centers if not s.is_uniform else np.zeros((0, dof)) for s in samplers]
    start = np.cumsum([0] + [len(c) for c in centers]).astype(np.int32)
    table = np.concatenate(centers) if start[-1] else np.zeros((1, dof))
    if capacity > len(table):
        table = np.concatenate([table, np.zeros((capacity - len(table), dof))])
    arrays.centers = wp.array(table.astype(np.float32), dtype=float, device=device)
    arrays.center_start = wp.array(start, dtype=wp.int32, device=device)
    ref = mixtures[0] if mixtures else samplers[0] if samplers else None
    arrays.sigma = float(np.sqrt(ref.sigma2)) if ref is not None else 1.0
    arrays.mix = float(ref.mix) if ref is not None else 0.0
    arrays.wide = float(ref.wide) if ref is not None else 0.0
    simd = bool(simd) and dof <= SIMD_MAX_DOF
    arrays.simd = int(simd)
    columns = np.zeros((dof, len(table) + 8) if simd else (1, 1), np.float32)
    if simd:
        columns[:, :len(table)] = table.T
    arrays.center_columns = wp.array(columns, dtype=float, device=device)
    return arrays
