"""Robot-sphere collision against exact primitives or a voxel distance field, plus self-collision.

A configuration is valid when it is inside the joint limits, no two spheres of a self-collision link
pair overlap, and every sphere keeps positive clearance from the environment. Per-link bounding
spheres are tested first, gripper first (links are visited from the tip, where most contacts are).
"""

from pathlib import Path

import warp as wp

from .fk import fk_links, interpolate_rows
from .types import BACKEND_VOXELS, PRIM_BOX, PRIM_CYLINDER, EnvArrays, RobotArrays

wp.set_module_options({"enable_backward": False})

FAR = wp.constant(1.0e6)
# Limits of the CPU SIMD path (the local tables in simd_collide.inc); larger robots use the Warp path.
SIMD_MAX_LINKS = wp.constant(64)
SIMD_MAX_SPHERES = wp.constant(256)
SIMD_MAX_DOF = wp.constant(16)


@wp.func
def box_near(offset: wp.vec3, half: wp.vec3, reach: float) -> bool:
    """A sphere of radius `reach` at `offset` from a bounding box's centre may touch the box (half extents
    `half`): the cull after the bounding sphere's, where a thin board's sphere is wide."""
    return wp.abs(offset[0]) < half[0] + reach and wp.abs(offset[1]) < half[1] + reach and \
        wp.abs(offset[2]) < half[2] + reach


@wp.func
def primitive_distance(kind: int, world_to_local: wp.transform, size: wp.vec3, p: wp.vec3) -> float:
    """Exact signed distance from point p to a box, cylinder or sphere."""
    x = wp.transform_point(world_to_local, p)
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
def field_distance(field: wp.array4d(dtype=float), e: int, origin: wp.vec3, inv_voxel: float, p: wp.vec3) -> float:
    """Trilinearly interpolated distance field; outside the grid counts as free space."""
    g = (p - origin) * inv_voxel
    i = int(wp.floor(g[0]))
    j = int(wp.floor(g[1]))
    k = int(wp.floor(g[2]))
    if i < 0 or j < 0 or k < 0 or i >= field.shape[1] - 1 or j >= field.shape[2] - 1 or k >= field.shape[3] - 1:
        return FAR
    fx = g[0] - float(i)
    fy = g[1] - float(j)
    fz = g[2] - float(k)
    c00 = wp.lerp(field[e, i, j, k], field[e, i + 1, j, k], fx)
    c10 = wp.lerp(field[e, i, j + 1, k], field[e, i + 1, j + 1, k], fx)
    c01 = wp.lerp(field[e, i, j, k + 1], field[e, i + 1, j, k + 1], fx)
    c11 = wp.lerp(field[e, i, j + 1, k + 1], field[e, i + 1, j + 1, k + 1], fx)
    return wp.lerp(wp.lerp(c00, c10, fy), wp.lerp(c01, c11, fy), fz)


@wp.func
def robot_spheres(
    # Model
    robot: RobotArrays,
    # In
    q_in: wp.array2d(dtype=float),
    row: int,
    # Scratch
    slot: int,
    link_pose: wp.array2d(dtype=wp.transform),
    # Out
    sphere_out: wp.array2d(dtype=wp.vec3),
):
    """FK, then world centres: sphere s in column s, link l's bounding sphere in column S + l."""
    fk_links(robot, q_in, row, slot, link_pose)
    num_spheres = robot.sphere_radius.shape[0]
    for l in range(robot.num_links):
        start = robot.link_sphere_start[l]
        end = robot.link_sphere_start[l + 1]
        if end > start:
            pose = link_pose[slot, l]
            rot = wp.quat_to_matrix(wp.transform_get_rotation(pose))
            pos = wp.transform_get_translation(pose)
            sphere_out[slot, num_spheres + l] = rot * robot.link_bound_center[l] + pos
            for s in range(start, end):
                sphere_out[slot, s] = rot * robot.sphere_center[s] + pos


@wp.func
def link_spheres(robot: RobotArrays, link_pose: wp.array2d(dtype=wp.transform), slot: int, l: int,
                 sphere_out: wp.array2d(dtype=wp.vec3)):
    """World centres of link l's spheres (after `fk_links`)."""
    pose = link_pose[slot, l]
    rot = wp.quat_to_matrix(wp.transform_get_rotation(pose))
    pos = wp.transform_get_translation(pose)
    for s in range(robot.link_sphere_start[l], robot.link_sphere_start[l + 1]):
        sphere_out[slot, s] = rot * robot.sphere_center[s] + pos


# --------------------------------------------------------------------------- CPU SIMD path
# Fused multiply-adds (the vector units have them; Warp's default flags do not contract).
SIMD_SINCOS = Path(__file__).with_name("simd_sincos.inc").read_text()
_SIMD_CORE = ("#pragma clang fp contract(fast)\n"
              f"const int SIMD_MAX_LINKS = {SIMD_MAX_LINKS};\nconst int SIMD_MAX_SPHERES = {SIMD_MAX_SPHERES};\n"
              f"const int SIMD_MAX_DOF = {SIMD_MAX_DOF};\n"
              + Path(__file__).with_name("simd_collide.inc").read_text().replace(
                  "//#insert simd_sincos.inc (vsincos; collide.py inserts the file here)\n", SIMD_SINCOS))
# CUDA modules compile these functions too, but never call them (EnvArrays.native is 0 there).
CUDA_GUARD = "#if defined(__CUDA_ARCH__)\n{cuda}\n#else\n{cpu}\n#endif\n"


@wp.func_native(CUDA_GUARD.format(cuda="return false;", cpu=_SIMD_CORE + r"""
float qa[SIMD_MAX_DOF], qb[SIMD_MAX_DOF], dq[SIMD_MAX_DOF];
for (int j = 0; j < robot.dof; ++j) {
    qa[j] = wp::index(a_in, a_row, j);
    qb[j] = wp::index(b_in, b_row, j);
    dq[j] = qb[j] - qa[j];
}
int bits = 0;
while ((1 << bits) < steps) ++bits;
int next_end = check_a ? 0 : 1;  // endpoint a (if checked), then b, then the interior bit-reversed
int next_i = 1;
int checks = 0;
bool edge_free = true;
while (edge_free) {
    int ks[8];
    int n = 0;
    while (n < 8) {
        if (next_end <= 1) {
            ks[n++] = next_end == 0 ? 0 : steps;
            ++next_end;
            continue;
        }
        int k = -1;
        while (next_i < (1 << bits)) {
            const int r = bits == 0 ? 0 : (int)(__builtin_bitreverse32((unsigned)next_i++) >> (32 - bits));
            if (r < steps) { k = r; break; }
        }
        if (k < 0) break;
        ks[n++] = k;
    }
    if (n == 0) break;
    vi kv;
    for (int w = 0; w < 8; ++w) kv[w] = ks[w < n ? w : n - 1];
    const vf t = __builtin_convertvector(kv, vf) / (float)steps;
    vf q[SIMD_MAX_DOF];
    for (int j = 0; j < robot.dof; ++j) q[j] = qa[j] + t * dq[j];
    for (int w = 0; w < 8; ++w)  // the far end is b itself, as in interpolate_rows
        if (kv[w] == steps)
            for (int j = 0; j < robot.dof; ++j) q[j][w] = qb[j];
    checks += n;
    if (collide_block(q, false) != 0) edge_free = false;
}
wp::index(checks_inout, checks_row) += checks;
return edge_free;
"""))
def simd_segment_free(robot: RobotArrays, env: EnvArrays, e: int, a_in: wp.array2d(dtype=float), a_row: int,
                      b_in: wp.array2d(dtype=float), b_row: int, steps: int, check_a: bool,
                      checks_inout: wp.array(dtype=wp.int32), checks_row: int) -> bool:
    """`segment_free` with 8 configurations of the edge per SIMD block (same points, same order)."""
    ...


@wp.func_native(CUDA_GUARD.format(cuda="", cpu=_SIMD_CORE + r"""
const int n = q_in.shape[0] - row0 < 8 ? q_in.shape[0] - row0 : 8;
vf q[SIMD_MAX_DOF];
for (int j = 0; j < robot.dof; ++j)
    for (int w = 0; w < 8; ++w) q[j][w] = wp::index(q_in, row0 + (w < n ? w : n - 1), j);
const int hit = collide_block(q, true);
for (int w = 0; w < n; ++w) wp::index(valid_out, row0 + w) = (hit >> w) & 1 ? 0 : 1;
"""))
def simd_states_valid(robot: RobotArrays, env: EnvArrays, e: int, q_in: wp.array2d(dtype=float), row0: int,
                      valid_out: wp.array(dtype=wp.int32)):
    """Validity of rows row0 .. row0 + 7 of q_in (fewer at the end) in one SIMD block."""
    ...


@wp.func
def simd_fits(robot: RobotArrays, env: EnvArrays) -> bool:
    return (env.native != 0 and robot.num_links <= SIMD_MAX_LINKS and robot.dof <= SIMD_MAX_DOF
            and robot.sphere_radius.shape[0] <= SIMD_MAX_SPHERES)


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
    sphere_world: wp.array2d(dtype=wp.vec3),
) -> bool:
    for j in range(robot.dof):
        if q_in[row, j] < robot.lower[j] or q_in[row, j] > robot.upper[j]:
            return False
    # FK and link bounding spheres first; a link's spheres are placed only once a test needs them
    # (bit l of `placed`), which skips most of them for configurations away from obstacles.
    fk_links(robot, q_in, row, slot, link_pose)
    num_spheres = robot.sphere_radius.shape[0]
    for l in range(robot.num_links):
        if robot.link_sphere_start[l + 1] > robot.link_sphere_start[l]:
            sphere_world[slot, num_spheres + l] = wp.transform_point(link_pose[slot, l], robot.link_bound_center[l])
    eager = robot.num_links > 31
    placed = int(0)
    if eager:
        robot_spheres(robot, q_in, row, slot, link_pose, sphere_world)
    k0 = env.prim_start[e]
    k1 = env.prim_start[e + 1]
    voxels = env.backend == BACKEND_VOXELS
    # Environment, tip links first; a link whose bounding sphere clears everything is skipped.
    for i in range(robot.env_links.shape[0]):
        l = robot.env_links[i]
        start = robot.link_sphere_start[l]
        end = robot.link_sphere_start[l + 1]
        bound = robot.link_bound_radius[l]
        c = sphere_world[slot, num_spheres + l]
        if voxels:
            if field_distance(env.field, e, env.field_origin, env.field_inv_voxel, c) - env.field_margin > bound:
                continue
            if not eager and ((placed >> l) & 1) == 0:
                link_spheres(robot, link_pose, slot, l, sphere_world)
                placed = placed | (1 << l)
            for s in range(start, end):
                d = field_distance(env.field, e, env.field_origin, env.field_inv_voxel, sphere_world[slot, s])
                if d - env.field_margin <= robot.sphere_radius[s]:
                    return False
        elif box_near(c - env.env_bound_center[e], env.env_bound_half[e], bound):  # (else near no primitive)
            for k in range(k0, k1):
                # Cheap culls before the exact distance: the bounding sphere, then the bounding box.
                reach = bound + env.prim_bound_radius[k]
                offset = c - env.prim_bound_center[k]
                if wp.length_sq(offset) >= reach * reach:
                    continue
                if not box_near(offset, env.prim_bound_half[k], bound):
                    continue
                kind = env.prim_type[k]
                xf = env.prim_world_to_local[k]
                size = env.prim_size[k]
                if primitive_distance(kind, xf, size, c) > bound:
                    continue
                if not eager and ((placed >> l) & 1) == 0:
                    link_spheres(robot, link_pose, slot, l, sphere_world)
                    placed = placed | (1 << l)
                for s in range(start, end):
                    if primitive_distance(kind, xf, size, sphere_world[slot, s]) <= robot.sphere_radius[s]:
                        return False
    # Self-collision between link pairs that can move relative to each other.
    for p in range(robot.self_link_a.shape[0]):
        a = robot.self_link_a[p]
        b = robot.self_link_b[p]
        reach = robot.link_bound_radius[a] + robot.link_bound_radius[b]
        if wp.length_sq(sphere_world[slot, num_spheres + a] - sphere_world[slot, num_spheres + b]) >= reach * reach:
            continue
        if not eager and ((placed >> a) & 1) == 0:
            link_spheres(robot, link_pose, slot, a, sphere_world)
            placed = placed | (1 << a)
        if not eager and ((placed >> b) & 1) == 0:
            link_spheres(robot, link_pose, slot, b, sphere_world)
            placed = placed | (1 << b)
        cb = sphere_world[slot, num_spheres + b]
        rb = robot.link_bound_radius[b]
        for s in range(robot.link_sphere_start[a], robot.link_sphere_start[a + 1]):
            ps = sphere_world[slot, s]
            rs = robot.sphere_radius[s]
            if wp.length_sq(ps - cb) >= (rs + rb) * (rs + rb):
                continue
            for t in range(robot.link_sphere_start[b], robot.link_sphere_start[b + 1]):
                touch = rs + robot.sphere_radius[t]
                if wp.length_sq(ps - sphere_world[slot, t]) < touch * touch:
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
    sphere_world: wp.array2d(dtype=wp.vec3),
    # Out
    valid_out: wp.array(dtype=wp.int32),
):
    tid = wp.tid()
    slot = tid % link_pose.shape[0]  # the CPU runs threads in turn: one cache-hot scratch row
    valid_out[tid] = wp.where(config_valid(robot, env, 0, q_in, tid, slot, link_pose, sphere_world), 1, 0)


@wp.kernel
def valid_states_simd_kernel(
    # Model
    robot: RobotArrays,
    env: EnvArrays,
    # In
    q_in: wp.array2d(dtype=float),
    # Out
    valid_out: wp.array(dtype=wp.int32),
):
    """CPU SIMD form of `valid_states_kernel`: thread i checks rows 8 i .. 8 i + 7."""
    simd_states_valid(robot, env, 0, q_in, 8 * wp.tid(), valid_out)


@wp.func
def bit_reverse(i: int, bits: int) -> int:
    r = int(0)
    n = i
    for _ in range(bits):
        r = r * 2 + n % 2
        n = n // 2
    return r


@wp.func
def segment_free(
    # Model
    robot: RobotArrays,
    env: EnvArrays,
    # In
    e: int,
    a_in: wp.array2d(dtype=float),
    a_row: int,
    b_in: wp.array2d(dtype=float),
    b_row: int,
    steps: int,
    check_a: bool,
    # Scratch
    q_scratch: wp.array2d(dtype=float),
    scratch_row: int,
    link_pose: wp.array2d(dtype=wp.transform),
    sphere_world: wp.array2d(dtype=wp.vec3),
    slot: int,
    # In/Out
    checks_inout: wp.array(dtype=wp.int32),
    checks_row: int,
) -> bool:
    """Are all `steps` + 1 evenly spaced configurations from a to b valid?

    The endpoints (a only when `check_a`), then the interior points coarse-to-fine in
    bit-reversed order, so a colliding edge usually exits after a few checks. The configurations
    checked are added to `checks_inout[checks_row]`.
    """
    if simd_fits(robot, env):
        return simd_segment_free(robot, env, e, a_in, a_row, b_in, b_row, steps, check_a, checks_inout, checks_row)
    checks = int(0)
    free = bool(True)
    first = int(1)
    if check_a:
        first = int(0)
    for end in range(first, 2):
        if free:
            interpolate_rows(a_in, a_row, b_in, b_row, float(end), robot.dof, q_scratch, scratch_row)
            checks += 1
            free = config_valid(robot, env, e, q_scratch, scratch_row, slot, link_pose, sphere_world)
    bits = int(0)
    while (int(1) << bits) < steps:
        bits += 1
    i = int(1)
    while free and i < (int(1) << bits):
        k = bit_reverse(i, bits)
        if k < steps:
            interpolate_rows(a_in, a_row, b_in, b_row, float(k) / float(steps), robot.dof, q_scratch, scratch_row)
            checks += 1
            free = config_valid(robot, env, e, q_scratch, scratch_row, slot, link_pose, sphere_world)
        i += 1
    checks_inout[checks_row] = checks_inout[checks_row] + checks
    return free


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
    sphere_world: wp.array2d(dtype=wp.vec3),
    # In/Out
    checks_inout: wp.array(dtype=wp.int32),  # per edge: configurations checked (added to)
    # Out
    valid_out: wp.array(dtype=wp.int32),
):
    """Edge a->b (both endpoints included) sampled at `steps_in` + 1 evenly spaced configurations."""
    tid = wp.tid()
    slot = tid % link_pose.shape[0]
    free = segment_free(robot, env, 0, a_in, tid, b_in, tid, steps_in[tid], True,
                        q_scratch, slot, link_pose, sphere_world, slot, checks_inout, tid)
    valid_out[tid] = wp.where(free, 1, 0)


@wp.kernel
def sphere_report_kernel(
    # Model
    robot: RobotArrays,
    env: EnvArrays,
    # In
    q_in: wp.array2d(dtype=float),
    # Scratch
    link_pose: wp.array2d(dtype=wp.transform),
    sphere_world: wp.array2d(dtype=wp.vec3),
    # Out
    clearance_out: wp.array2d(dtype=float),
    nearest_prim_out: wp.array2d(dtype=wp.int32),
):
    """Per-sphere clearance (distance minus radius) and nearest primitive, for reports and tests."""
    tid = wp.tid()
    slot = tid % link_pose.shape[0]
    robot_spheres(robot, q_in, tid, slot, link_pose, sphere_world)
    for s in range(robot.sphere_radius.shape[0]):
        p = sphere_world[slot, s]
        best = FAR
        nearest = int(-1)
        if env.backend == BACKEND_VOXELS:
            best = field_distance(env.field, 0, env.field_origin, env.field_inv_voxel, p) - env.field_margin
        else:
            for k in range(env.prim_start[0], env.prim_start[1]):
                d = primitive_distance(env.prim_type[k], env.prim_world_to_local[k], env.prim_size[k], p)
                if d < best:
                    best = d
                    nearest = k
        clearance_out[tid, s] = best - robot.sphere_radius[s]
        nearest_prim_out[tid, s] = nearest
