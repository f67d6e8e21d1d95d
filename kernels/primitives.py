"""FIRE local primitives: projection points Pi(x) and CONTAINS (seed paper Sec. IV-A, Alg. 1).

Pi(x) stacks the world positions of P link frames (FIRE's projections) for a configuration x; a
local grid of side `side` centred at v contains a point pi when v - side/2 <= pi < v + side/2 on
every axis (half-open like octomap keys, so a point lies in at most one grid of a lattice).
"""

import warp as wp

from .fk import fk_links
from .types import BlockGrid, RobotArrays
from .voxelize import near_blocks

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
def goal_blocks_kernel(
    # Model (the robot, as `projection_points_kernel`; the grid, as `voxelize.near_blocks_kernel`)
    robot: RobotArrays,
    proj_link_in: wp.array(dtype=wp.int32),
    grid: BlockGrid,
    # In
    q_in: wp.array2d(dtype=float),  # row 0: the target
    num_prims: int,
    prim_in: wp.array2d(dtype=wp.float64),
    near: wp.float64,
    # In/Out (all zero before and after)
    occupied_inout: wp.array3d(dtype=wp.uint64),
    # Scratch
    link_pose: wp.array2d(dtype=wp.transform),
    edge_out: wp.array2d(dtype=wp.int32),
    edge_count: wp.array(dtype=wp.int32),
    block_index: wp.array2d(dtype=wp.int32),
    # Out
    point_out: wp.array(dtype=wp.vec3),  # the target's projection points
    flat_point_out: wp.array2d(dtype=float),  # the same, row 0 = x, y, z of each (the embedding's layout)
    key_out: wp.array2d(dtype=wp.int64),
    code_out: wp.array(dtype=wp.uint64),
    count_out: wp.array(dtype=wp.int32),  # as `voxelize.near_blocks_kernel`'s
):
    """One thread: a near FIRE query's occupancy in one launch: the target's projection points (as
    `projection_points_kernel`), then the packed blocks near them (`voxelize.near_blocks_kernel`)."""
    fk_links(robot, q_in, 0, 0, link_pose)
    for p in range(proj_link_in.shape[0]):
        point = wp.transform_get_translation(link_pose[0, proj_link_in[p]])
        point_out[p] = point
        for k in range(3):
            flat_point_out[0, 3 * p + k] = point[k]
    near_blocks(grid, num_prims, prim_in, near, point_out, proj_link_in.shape[0], occupied_inout, edge_out, edge_count,
                block_index, key_out, code_out, count_out)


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


@wp.func
def select_near_grids(key_in: wp.array2d(dtype=wp.int64), code_in: wp.array(dtype=wp.uint64), num_grids: int,
                      side: wp.float64, point_in: wp.array(dtype=wp.vec3), num_points: int, near2: float,
                      center_out: wp.array2d(dtype=float), code_out: wp.array(dtype=wp.uint64)) -> int:
    """The local grids g < num_grids (lattice key_in[g], side `side`, code code_in[g]) whose centre lies
    within sqrt(near2) of one of point_in[:num_points], in order: centre to center_out[:, n], code to
    code_out[n] -> n. The centres are `LocalGrids.centers` (float64) rounded to float."""
    n = int(0)
    half = wp.float64(0.5)
    for g in range(num_grids):
        c = wp.vec3(float((wp.float64(key_in[g, 0]) + half) * side), float((wp.float64(key_in[g, 1]) + half) * side),
                    float((wp.float64(key_in[g, 2]) + half) * side))
        close = bool(False)
        for p in range(num_points):
            d = c - point_in[p]
            if wp.dot(d, d) <= near2:
                close = True
        if close:
            for k in range(3):
                center_out[k, n] = c[k]
            code_out[n] = code_in[g]
            n += 1
    return n


@wp.kernel
def near_grids_kernel(
    # In
    key_in: wp.array2d(dtype=wp.int64),
    code_in: wp.array(dtype=wp.uint64),
    num_grids: int,
    side: wp.float64,
    point_in: wp.array(dtype=wp.vec3),
    num_points: int,
    near2: float,
    # Out
    center_out: wp.array2d(dtype=float),
    code_out: wp.array(dtype=wp.uint64),
    count_out: wp.array(dtype=wp.int32),
):
    """One thread: `select_near_grids`; count_out[0] = the grids kept."""
    count_out[0] = select_near_grids(key_in, code_in, num_grids, side, point_in, num_points, near2, center_out,
                                     code_out)
