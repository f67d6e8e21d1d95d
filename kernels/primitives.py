"""FIRE local primitives: projection points Pi(x), CONTAINS and x_proj (seed paper Sec. IV-A, Alg. 1).

Pi(x) stacks the world positions of P link frames (FIRE's projections) for a configuration x; a
local grid of side `side` centred at v contains a point pi when v - side/2 <= pi < v + side/2 on
every axis (half-open like octomap keys, so a point lies in at most one grid of a lattice).
"""

import warp as wp

from .fk import RobotArrays, fk_links

wp.set_module_options({"enable_backward": False})


@wp.kernel
def projection_points_kernel(
    # Model
    robot: RobotArrays,
    proj_link_in: wp.array(dtype=wp.int32),
    # In
    q_in: wp.array2d(dtype=float),
    # Scratch
    link_pose: wp.array2d(dtype=wp.transform),
    # Out
    point_out: wp.array2d(dtype=wp.vec3),
):
    """point_out[b, p] = origin of link proj_link_in[p] at configuration q_in[b]."""
    tid = wp.tid()
    slot = tid % link_pose.shape[0]  # the CPU runs threads in turn: one scratch row serves all
    fk_links(robot, q_in, tid, slot, link_pose)
    for p in range(proj_link_in.shape[0]):
        point_out[tid, p] = wp.transform_get_translation(link_pose[slot, proj_link_in[p]])


@wp.kernel
def contains_kernel(
    # In
    center_in: wp.array(dtype=wp.vec3),
    half_side: float,
    point_in: wp.array2d(dtype=wp.vec3),
    # Out
    contains_out: wp.array3d(dtype=wp.int8),
):
    """contains_out[g, w, p] = 1 when grid g's box holds projection p of waypoint w (Alg. 1, l. 6)."""
    g, w, p = wp.tid()
    d = point_in[w, p] - center_in[g]
    inside = int(1)
    for k in range(3):
        if d[k] < -half_side or d[k] >= half_side:
            inside = 0
    contains_out[g, w, p] = wp.int8(inside)


@wp.kernel
def x_proj_kernel(
    # In
    center_in: wp.array(dtype=wp.vec3),
    target_point_in: wp.array2d(dtype=wp.vec3),
    target_index_in: wp.array(dtype=wp.int32),
    # Out
    x_proj_out: wp.array2d(dtype=float),
):
    """x_proj_out[i, p] = || v_i - pi_p(x_target_i) || with x_target_i = targets[target_index_in[i]].

    One thread per grid, looping over the projections (on the CPU a thread per value cost more in
    launch bookkeeping than the distances)."""
    i = wp.tid()
    t = target_index_in[i]
    for p in range(x_proj_out.shape[1]):
        x_proj_out[i, p] = wp.length(center_in[i] - target_point_in[t, p])
