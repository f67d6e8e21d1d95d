"""Robot-sphere collision against exact primitives or a voxel distance field, plus self-collision.

A configuration is valid when it is inside the joint limits, no two spheres of a self-collision link
pair overlap, and every sphere keeps positive clearance from the environment. Per-link bounding
spheres are tested first, gripper first (links are visited from the tip, where most contacts are).
"""

import warp as wp

from .fk import RobotArrays, fk_links, interpolate_row

wp.set_module_options({"enable_backward": False})

PRIM_BOX = wp.constant(0)
PRIM_CYLINDER = wp.constant(1)
PRIM_SPHERE = wp.constant(2)
BACKEND_PRIMITIVES = wp.constant(0)
BACKEND_VOXELS = wp.constant(1)
FAR = wp.constant(1.0e6)


@wp.struct
class EnvArrays:
    """E environments: primitives (world->local poses, shape parameters) or distance fields.

    Environment e owns primitives [prim_start[e], prim_start[e+1]) and distance field field[e], so a
    batched planner can serve many problems in one launch.
    """

    backend: int
    prim_start: wp.array(dtype=wp.int32)
    prim_type: wp.array(dtype=wp.int32)
    prim_world_to_local: wp.array(dtype=wp.transform)
    # box: half extents; cylinder: (radius, half height, 0); sphere: (radius, 0, 0)
    prim_size: wp.array(dtype=wp.vec3)
    prim_bound_center: wp.array(dtype=wp.vec3)  # world bounding sphere of each primitive
    prim_bound_radius: wp.array(dtype=float)
    # Signed distance (m) to the occupied voxels, sampled at voxel centres.
    field: wp.array4d(dtype=float)
    field_origin: wp.vec3  # centre of voxel (0, 0, 0)
    field_inv_voxel: float
    field_margin: float  # subtracted from interpolated distances (covers interpolation error)


@wp.func
def primitive_distance(env: EnvArrays, k: int, p: wp.vec3) -> float:
    """Exact signed distance from point p to primitive k."""
    x = wp.transform_point(env.prim_world_to_local[k], p)
    size = env.prim_size[k]
    kind = env.prim_type[k]
    if kind == PRIM_BOX:
        d = wp.vec3(wp.abs(x[0]) - size[0], wp.abs(x[1]) - size[1], wp.abs(x[2]) - size[2])
        outside = wp.length(wp.vec3(wp.max(d[0], 0.0), wp.max(d[1], 0.0), wp.max(d[2], 0.0)))
        return outside + wp.min(wp.max(d[0], wp.max(d[1], d[2])), 0.0)
    if kind == PRIM_CYLINDER:
        dr = wp.sqrt(x[0] * x[0] + x[1] * x[1]) - size[0]
        dz = wp.abs(x[2]) - size[1]
        outside = wp.sqrt(wp.max(dr, 0.0) * wp.max(dr, 0.0) + wp.max(dz, 0.0) * wp.max(dz, 0.0))
        return outside + wp.min(wp.max(dr, dz), 0.0)
    return wp.length(x) - size[0]


@wp.func
def field_distance(env: EnvArrays, e: int, p: wp.vec3) -> float:
    """Trilinearly interpolated distance field; outside the grid counts as free space."""
    g = (p - env.field_origin) * env.field_inv_voxel
    nx = env.field.shape[1]
    ny = env.field.shape[2]
    nz = env.field.shape[3]
    i = int(wp.floor(g[0]))
    j = int(wp.floor(g[1]))
    k = int(wp.floor(g[2]))
    if i < 0 or j < 0 or k < 0 or i >= nx - 1 or j >= ny - 1 or k >= nz - 1:
        return FAR
    fx = g[0] - float(i)
    fy = g[1] - float(j)
    fz = g[2] - float(k)
    c00 = wp.lerp(env.field[e, i, j, k], env.field[e, i + 1, j, k], fx)
    c10 = wp.lerp(env.field[e, i, j + 1, k], env.field[e, i + 1, j + 1, k], fx)
    c01 = wp.lerp(env.field[e, i, j, k + 1], env.field[e, i + 1, j, k + 1], fx)
    c11 = wp.lerp(env.field[e, i, j + 1, k + 1], env.field[e, i + 1, j + 1, k + 1], fx)
    return wp.lerp(wp.lerp(c00, c10, fy), wp.lerp(c01, c11, fy), fz) - env.field_margin


@wp.func
def env_distance(env: EnvArrays, e: int, p: wp.vec3, radius: float) -> float:
    """Signed distance from p to environment e; exact only where it is below `radius`."""
    if env.backend == BACKEND_VOXELS:
        return field_distance(env, e, p)
    best = FAR
    for k in range(env.prim_start[e], env.prim_start[e + 1]):
        # Bounding-sphere cull: a primitive farther than `radius` cannot decide the answer.
        if wp.length(p - env.prim_bound_center[k]) - env.prim_bound_radius[k] < wp.min(radius, best):
            best = wp.min(best, primitive_distance(env, k, p))
    return best


@wp.func
def link_env_free(robot: RobotArrays, env: EnvArrays, e: int, pose: wp.transform, l: int) -> bool:
    start = robot.link_sphere_start[l]
    end = robot.link_sphere_start[l + 1]
    if start == end:
        return True
    bound = robot.link_bound_radius[l]
    if env_distance(env, e, wp.transform_point(pose, robot.link_bound_center[l]), bound) > bound:
        return True
    for s in range(start, end):
        r = robot.sphere_radius[s]
        if env_distance(env, e, wp.transform_point(pose, robot.sphere_center[s]), r) <= r:
            return False
    return True


@wp.func
def links_overlap(robot: RobotArrays, pose_a: wp.transform, a: int, pose_b: wp.transform, b: int) -> bool:
    ca = wp.transform_point(pose_a, robot.link_bound_center[a])
    cb = wp.transform_point(pose_b, robot.link_bound_center[b])
    if wp.length(ca - cb) >= robot.link_bound_radius[a] + robot.link_bound_radius[b]:
        return False
    for s in range(robot.link_sphere_start[a], robot.link_sphere_start[a + 1]):
        ps = wp.transform_point(pose_a, robot.sphere_center[s])
        for t in range(robot.link_sphere_start[b], robot.link_sphere_start[b + 1]):
            pt = wp.transform_point(pose_b, robot.sphere_center[t])
            if wp.length(ps - pt) < robot.sphere_radius[s] + robot.sphere_radius[t]:
                return True
    return False


@wp.func
def config_valid(
    # Model
    robot: RobotArrays,
    env: EnvArrays,
    # In
    e: int,
    q_in: wp.array2d(dtype=float),
    row: int,
    # Scratch
    slot: int,
    link_pose: wp.array2d(dtype=wp.transform),
) -> bool:
    for j in range(robot.dof):
        if q_in[row, j] < robot.lower[j] or q_in[row, j] > robot.upper[j]:
            return False
    fk_links(robot, q_in, row, slot, link_pose)
    for i in range(robot.env_links.shape[0]):
        l = robot.env_links[i]
        if not link_env_free(robot, env, e, link_pose[slot, l], l):
            return False
    for p in range(robot.self_link_a.shape[0]):
        a = robot.self_link_a[p]
        b = robot.self_link_b[p]
        if links_overlap(robot, link_pose[slot, a], a, link_pose[slot, b], b):
            return False
    return True


@wp.kernel
def valid_states_kernel(
    # Model
    robot: RobotArrays,
    env: EnvArrays,
    # In
    q_in: wp.array2d(dtype=float),
    # Scratch
    link_pose: wp.array2d(dtype=wp.transform),
    # Out
    valid_out: wp.array(dtype=wp.int32),
):
    tid = wp.tid()
    valid_out[tid] = wp.where(config_valid(robot, env, 0, q_in, tid, tid, link_pose), 1, 0)


@wp.func
def bit_reverse(i: int, bits: int) -> int:
    r = int(0)
    n = i
    for _ in range(bits):
        r = r * 2 + n % 2
        n = n // 2
    return r


@wp.kernel
def valid_edges_kernel(
    # Model
    robot: RobotArrays,
    env: EnvArrays,
    # In
    a_in: wp.array2d(dtype=float),
    b_in: wp.array2d(dtype=float),
    steps_in: wp.array(dtype=wp.int32),
    # Scratch
    q_scratch: wp.array2d(dtype=float),
    link_pose: wp.array2d(dtype=wp.transform),
    # Out
    valid_out: wp.array(dtype=wp.int32),
):
    """Edge a->b is valid when all `steps_in` + 1 evenly spaced configurations are.

    Endpoints first, then the interior points coarse-to-fine (bit-reversed order), so a collision
    is usually found after a few checks and the loop exits.
    """
    tid = wp.tid()
    n = steps_in[tid]
    result = int(1)
    for e in range(2):
        interpolate_row(a_in, b_in, tid, float(e), robot.dof, tid, q_scratch)
        if result == 1 and not config_valid(robot, env, 0, q_scratch, tid, tid, link_pose):
            result = 0
    bits = int(0)
    while (int(1) << bits) < n:
        bits += 1
    m = int(1) << bits
    i = int(1)
    while result == 1 and i < m:
        k = bit_reverse(i, bits)
        if k < n:
            interpolate_row(a_in, b_in, tid, float(k) / float(n), robot.dof, tid, q_scratch)
            if not config_valid(robot, env, 0, q_scratch, tid, tid, link_pose):
                result = 0
        i += 1
    valid_out[tid] = result


@wp.kernel
def sphere_report_kernel(
    # Model
    robot: RobotArrays,
    env: EnvArrays,
    sphere_link: wp.array(dtype=wp.int32),
    # In
    q_in: wp.array2d(dtype=float),
    # Scratch
    link_pose: wp.array2d(dtype=wp.transform),
    # Out
    clearance_out: wp.array2d(dtype=float),
    nearest_prim_out: wp.array2d(dtype=wp.int32),
):
    """Per-sphere clearance (distance minus radius) and nearest primitive, for reports and tests."""
    tid = wp.tid()
    fk_links(robot, q_in, tid, tid, link_pose)
    for s in range(robot.sphere_radius.shape[0]):
        p = wp.transform_point(link_pose[tid, sphere_link[s]], robot.sphere_center[s])
        r = robot.sphere_radius[s]
        best = FAR
        nearest = int(-1)
        if env.backend == BACKEND_VOXELS:
            best = field_distance(env, 0, p)
        else:
            for k in range(env.prim_start[0], env.prim_start[1]):
                d = primitive_distance(env, k, p)
                if d < best:
                    best = d
                    nearest = k
        clearance_out[tid, s] = best - r
        nearest_prim_out[tid, s] = nearest
