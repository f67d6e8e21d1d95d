"""Forward kinematics of a sphere-model robot: one `@wp.func` shared by every kernel."""

import warp as wp

wp.set_module_options({"enable_backward": False})

JOINT_REVOLUTE = wp.constant(1)
JOINT_PRISMATIC = wp.constant(2)


@wp.struct
class RobotArrays:
    """Flat kinematic and collision tables of a `firewarp.robot.RobotModel`."""

    link_parent: wp.array(dtype=wp.int32)
    link_origin: wp.array(dtype=wp.transform)
    link_joint_type: wp.array(dtype=wp.int32)
    link_axis: wp.array(dtype=wp.vec3)  # unit joint axes
    # For the CPU SIMD path: rotation of each joint origin, and which coordinate axis the joint axis
    # lies along (0, 1, 2; -1: a general axis), so that a check does not derive them per call.
    link_origin_rot: wp.array(dtype=wp.mat33)
    link_axis_index: wp.array(dtype=wp.int32)
    link_has_geometry: wp.array(dtype=wp.int32)  # 1: the link or a descendant has spheres (else no FK needed)
    link_q_index: wp.array(dtype=wp.int32)
    # Spheres are sorted by link: link l owns spheres [link_sphere_start[l], link_sphere_start[l+1]).
    link_sphere_start: wp.array(dtype=wp.int32)
    link_bound_center: wp.array(dtype=wp.vec3)  # bounding sphere of the link's spheres (link frame)
    link_bound_radius: wp.array(dtype=float)
    sphere_center: wp.array(dtype=wp.vec3)
    sphere_radius: wp.array(dtype=float)
    # Self-collision: link pairs whose spheres are tested against each other.
    self_link_a: wp.array(dtype=wp.int32)
    self_link_b: wp.array(dtype=wp.int32)
    # Links tested against the environment, tip first; links that never move are tested once on the host.
    env_links: wp.array(dtype=wp.int32)
    lower: wp.array(dtype=float)
    upper: wp.array(dtype=float)
    num_links: int
    dof: int


@wp.func
def fk_links(
    # Model
    robot: RobotArrays,
    # In
    q_in: wp.array2d(dtype=float),
    row: int,
    # Out
    slot: int,
    link_pose_out: wp.array2d(dtype=wp.transform),
):
    """World pose of every link for configuration `q_in[row]`, written to `link_pose_out[slot]`."""
    for l in range(robot.num_links):
        local = robot.link_origin[l]
        qi = robot.link_q_index[l]
        if qi >= 0:
            value = q_in[row, qi]
            axis = robot.link_axis[l]
            if robot.link_joint_type[l] == JOINT_PRISMATIC:
                local = wp.transform_multiply(local, wp.transform(axis * value, wp.quat_identity()))
            else:
                local = wp.transform_multiply(local, wp.transform(wp.vec3(0.0), wp.quat_from_axis_angle(axis, value)))
        parent = robot.link_parent[l]
        if parent >= 0:
            local = wp.transform_multiply(link_pose_out[slot, parent], local)
        link_pose_out[slot, l] = local


@wp.func_native("""
float d = 0.0f;
for (int j = 0; j < dof; ++j) {
    const float x = wp::index(a, ra, j) - wp::index(b, rb, j);
    d = d + x * x;
}
return d;
""")
def dist2_rows(a: wp.array2d(dtype=float), ra: int, b: wp.array2d(dtype=float), rb: int, dof: int) -> float:
    """Squared Euclidean distance between rows a[ra] and b[rb] (first dof columns). Native: Warp's
    generated code for this hot loop (nearest-node checks, steering) costs ~2x."""
    ...


@wp.func
def dist_rows(a: wp.array2d(dtype=float), ra: int, b: wp.array2d(dtype=float), rb: int, dof: int) -> float:
    """Euclidean distance between rows a[ra] and b[rb] (first dof columns)."""
    return wp.sqrt(dist2_rows(a, ra, b, rb, dof))


@wp.func_native("""
for (int j = 0; j < dof; ++j) {
    const float a = wp::index(a_in, a_row, j), b = wp::index(b_in, b_row, j);
    wp::index(q_out, out_row, j) = t == 1.0f ? b : a + t * (b - a);
}
""")
def interpolate_rows(
    # In
    a_in: wp.array2d(dtype=float),
    a_row: int,
    b_in: wp.array2d(dtype=float),
    b_row: int,
    t: float,
    dof: int,
    # Out
    q_out: wp.array2d(dtype=float),
    out_row: int,
):
    """q_out[out_row] = a + t (b - a), b itself at t = 1 (a + (b - a) can round an ulp past a joint
    limit that b sits on); native, as dist2_rows; out may be the row b."""
    ...


@wp.kernel
def sphere_centers_kernel(
    # Model
    robot: RobotArrays,
    sphere_link: wp.array(dtype=wp.int32),
    # In
    q_in: wp.array2d(dtype=float),
    # Out
    link_pose_out: wp.array2d(dtype=wp.transform),
    center_out: wp.array2d(dtype=wp.vec3),
):
    """World centres of all spheres for a batch of configurations (for tests and FIRE projections)."""
    tid = wp.tid()
    fk_links(robot, q_in, tid, tid, link_pose_out)
    for s in range(center_out.shape[1]):
        center_out[tid, s] = wp.transform_point(link_pose_out[tid, sphere_link[s]], robot.sphere_center[s])
