"""Occupancy of a scene's primitives on the CPU: the voxels `firewarp.scene._overlaps_voxels` sets.

`primitives_kernel` voxelises every primitive of a scene in one launch (one thread: the CPU runs a
launch's threads in turn, and one launch costs less than three), each by its test:

- `upright_box` (a box turned about z alone): every separating axis of the box
  and a voxel lies in the xy plane or along z, so the overlap test is a footprint over the bounding
  box's columns times one run of its layers; the footprint is taken row by row as the interval its
  slabs leave (a packed target's blocks set one OR each: `mark_span`), the columns at its ends (and rows an axis nearly along x leaves unclear) tested. The arithmetic is the per-voxel test's, operation for
  operation in float64 (no contraction into fused multiply-adds): on a world axis, where a face can lie
  on the voxel lattice, its dot products and reaches are exact there as here.
- `any_box` (a box in any orientation): column by column, the run its separating axes' slabs leave.
- `upright_round` (spheres and cylinders with a vertical axis): along each column (z) the
  overlap region is one interval, in closed form from the column's distance to the solid across z.
  Voxels whose centre lies within `edge_tol` of an end, and every voxel of a column at the edge of that
  distance's range (where a square root's error is not small), are listed for the host's per-voxel test.

The kernel writes one of two targets (`mark`'s overloads): a dense grid of bytes (`OccupancyGrid`) or
the grid packed in 4^3-voxel blocks of 64 bits (`PackedOccupancy`, FIRE's local grids), so a workspace's
local grids come from its primitives without the dense grid and its decomposition; a packed target's
non-empty blocks are then listed by the same launch (`compact`) unless voxels were left to the host.
`near_blocks_kernel` does the same for the blocks near a few points, its clip computed in the launch
(`PackedOccupancy.near_points`: a FIRE query near its goal).
"""

from typing import Any

import warp as wp

from .types import PRIM_BOX, PRIM_SPHERE, BlockGrid

wp.set_module_options({"enable_backward": False, "fuse_fp": False})


@wp.func
def centre(origin: wp.float64, size: wp.float64, index: int) -> wp.float64:
    """A voxel centre's coordinate, as VoxelGrid.centers computes it."""
    return origin + (wp.float64(index) + wp.float64(0.5)) * size


@wp.func
def mark(occupied_inout: wp.array3d(dtype=wp.uint8), offset: wp.vec3i, i: int, j: int, k: int):
    """A dense grid: voxel (i, j, k) occupied (`offset` unused)."""
    occupied_inout[i, j, k] = wp.uint8(1)


@wp.func
def mark(occupied_inout: wp.array3d(dtype=wp.uint64), offset: wp.vec3i, i: int, j: int, k: int):  # noqa: F811
    """Packed 4^3 blocks: voxel (i, j, k) + offset is bit (a % 4) * 16 + (b % 4) * 4 + c % 4 of block
    (a, b, c) // 4. A read-modify-write: the kernels writing blocks run on the CPU (one thread)."""
    a = i + offset[0]
    b = j + offset[1]
    c = k + offset[2]
    bit = wp.uint64(1) << wp.uint64((a % 4) * 16 + (b % 4) * 4 + c % 4)
    occupied_inout[a // 4, b // 4, c // 4] = occupied_inout[a // 4, b // 4, c // 4] | bit


@wp.func
def mark_run(occupied_inout: wp.array3d(dtype=wp.uint8), offset: wp.vec3i, i: int, j: int, k0: int, k1: int):
    """A dense grid: voxels (i, j, k0 .. k1 - 1) occupied."""
    for k in range(k0, k1):
        occupied_inout[i, j, k] = wp.uint8(1)


@wp.func
def mark_run(occupied_inout: wp.array3d(dtype=wp.uint64), offset: wp.vec3i, i: int, j: int, k0: int,  # noqa: F811
             k1: int):
    """Packed 4^3 blocks: voxels (i, j, k0 .. k1 - 1) as `mark` sets them (`mark_span` of one row)."""
    mark_span(occupied_inout, offset, i, j, j + 1, k0, k1)


@wp.func
def mark_span(occupied_inout: wp.array3d(dtype=wp.uint8), offset: wp.vec3i, i: int, j0: int, j1: int, k0: int,
              k1: int):
    """A dense grid: voxels (i, j0 .. j1 - 1, k0 .. k1 - 1) occupied."""
    for j in range(j0, j1):
        mark_run(occupied_inout, offset, i, j, k0, k1)


@wp.func
def mark_span(occupied_inout: wp.array3d(dtype=wp.uint64), offset: wp.vec3i, i: int, j0: int, j1: int,  # noqa: F811
              k0: int, k1: int):
    """Packed 4^3 blocks: voxels (i, j0 .. j1 - 1, k0 .. k1 - 1) as `mark` sets them, one OR per block
    they meet (a block's rows j are nibbles apart, so its z bits times a mask of them is exact)."""
    a = i + offset[0]
    shift = wp.uint64((a % 4) * 16)
    b = j0 + offset[1]
    b_end = j1 + offset[1]
    while b < b_end:
        nb = wp.min(b_end - b, 4 - b % 4)  # rows of the span in block column b // 4
        rows = wp.uint64(0)
        for t in range(nb):
            rows = rows | (wp.uint64(1) << wp.uint64(4 * (b % 4 + t)))
        c = k0 + offset[2]
        end = k1 + offset[2]
        while c < end:
            n = wp.min(end - c, 4 - c % 4)  # voxels of the run in block c // 4
            bits = ((((wp.uint64(1) << wp.uint64(n)) - wp.uint64(1)) << wp.uint64(c % 4)) * rows) << shift
            occupied_inout[a // 4, b // 4, c // 4] = occupied_inout[a // 4, b // 4, c // 4] | bits
            c += n
        b += nb


vec15d = wp.types.vector(length=15, dtype=wp.float64)


@wp.func
def position_of(prim: wp.array2d(dtype=wp.float64), b: int) -> wp.vec3d:
    return wp.vec3d(prim[b, 0], prim[b, 1], prim[b, 2])


@wp.func
def rotation_of(prim: wp.array2d(dtype=wp.float64), b: int) -> wp.mat33d:
    return wp.mat33d(prim[b, 3], prim[b, 4], prim[b, 5], prim[b, 6], prim[b, 7], prim[b, 8], prim[b, 9],
                     prim[b, 10], prim[b, 11])


@wp.func
def box_axis(rot: wp.mat33d, n: int) -> wp.vec3d:
    """Axis n of `_box_overlaps_voxels`: the world's (0-2), the box's (3-5), e_i x rot[:, j] (6-14)."""
    zero = wp.float64(0.0)
    one = wp.float64(1.0)
    if n < 3:
        return wp.vec3d(wp.where(n == 0, one, zero), wp.where(n == 1, one, zero), wp.where(n == 2, one, zero))
    if n < 6:
        return wp.vec3d(rot[0, n - 3], rot[1, n - 3], rot[2, n - 3])
    i = (n - 6) // 3
    j = (n - 6) % 3
    v = wp.vec3d(rot[0, j], rot[1, j], rot[2, j])
    if i == 0:
        return wp.vec3d(zero, -v[2], v[1])
    if i == 1:
        return wp.vec3d(v[2], zero, -v[0])
    return wp.vec3d(-v[1], v[0], zero)


@wp.func
def box_reach(rot: wp.mat33d, ext: wp.vec3d, half: wp.float64, a: wp.vec3d) -> wp.float64:
    """r_cube + r_box of `_box_overlaps_voxels` on axis a, summed in its order."""
    r_cube = half * ((wp.abs(a[0]) + wp.abs(a[1])) + wp.abs(a[2]))
    b0 = (rot[0, 0] * a[0] + rot[1, 0] * a[1]) + rot[2, 0] * a[2]
    b1 = (rot[0, 1] * a[0] + rot[1, 1] * a[1]) + rot[2, 1] * a[2]
    b2 = (rot[0, 2] * a[0] + rot[1, 2] * a[1]) + rot[2, 2] * a[2]
    r_box = (ext[0] * wp.abs(b0) + ext[1] * wp.abs(b1)) + ext[2] * wp.abs(b2)
    return r_cube + r_box


@wp.func
def tested_columns(occupied_inout: Any, offset: wp.vec3i, origin_y: wp.float64, size: wp.float64, py: wp.float64,
                   tx: wp.float64, ax: vec15d, ay: vec15d, reach: vec15d, horizontal: int, i: int, j0: int, j1: int,
                   first: int, last: int):
    """Columns j0 <= j <= j1 of row i that pass `_box_overlaps_voxels`'s test of an upright box's horizontal
    axes get layers first .. last set."""
    for j in range(j0, j1 + 1):
        ty = centre(origin_y, size, j) - py
        inside = int(1)
        for n in range(15):
            if (horizontal >> n) & 1 != 0:
                if wp.abs(tx * ax[n] + ty * ay[n]) > reach[n]:
                    inside = 0
        if inside != 0:
            mark_run(occupied_inout, offset, i, j, first, last + 1)


@wp.func
def upright_box(origin: wp.vec3d, size: wp.float64, half: wp.float64, offset: wp.vec3i,
                prim_in: wp.array2d(dtype=wp.float64), start: wp.vec3i, stop: wp.vec3i, occupied_inout: Any,
                b: int):
    """Marks the voxels of its index box [start, stop) that upright box b overlaps (prim_in: `primitives_kernel`'s
    rows; a box's size columns are its half extents)."""
    p = position_of(prim_in, b)
    rot = rotation_of(prim_in, b)
    ext = wp.vec3d(prim_in[b, 12], prim_in[b, 13], prim_in[b, 14])
    # The axes and their reaches depend on the box alone: computed once (the same values as per voxel).
    ax = vec15d()
    ay = vec15d()
    az = vec15d()
    reach = vec15d()
    vertical = int(0)  # bit n: axis n is vertical (its test reads z); horizontal: it lies in the xy plane
    horizontal = int(0)
    for n in range(15):
        a = box_axis(rot, n)
        ax[n] = a[0]
        ay[n] = a[1]
        az[n] = a[2]
        reach[n] = box_reach(rot, ext, half, a)
        if wp.length(a) >= wp.float64(1.0e-9):
            if a[0] == wp.float64(0.0) and a[1] == wp.float64(0.0):
                vertical = vertical | (1 << n)
            if a[2] == wp.float64(0.0):
                horizontal = horizontal | (1 << n)
    # The layers: every vertical axis's slab (an interval around the box's centre, so one run).
    first = stop[2]
    last = start[2] - 1
    for k in range(start[2], stop[2]):
        tz = centre(origin[2], size, k) - p[2]
        inside = int(1)
        for n in range(15):
            if (vertical >> n) & 1 != 0:
                if wp.abs(tz * az[n]) > reach[n]:
                    inside = 0
        if inside != 0:
            first = wp.min(first, k)
            last = wp.max(last, k)
    if last < first:
        return
    # The footprint row by row: each horizontal axis's slab bounds t_y to an interval; columns a voxel
    # or more inside every interval pass the per-column test (its float error is far below a voxel
    # times the axis's y component, >= 1e-6 here) and are set untested; the two columns at each end,
    # and every column of a row an axis with a smaller y component leaves unclear, take the test itself.
    inf = wp.float64(1.0e300)
    far = wp.max(wp.abs(centre(origin[1], size, start[1]) - p[1]), wp.abs(centre(origin[1], size, stop[1] - 1) - p[1]))
    for i in range(start[0], stop[0]):
        tx = centre(origin[0], size, i) - p[0]
        lo = -inf
        hi = inf
        state = int(0)  # 0: intervals, 1: empty, 2: test every column
        for n in range(15):
            if (horizontal >> n) & 1 != 0:
                c = tx * ax[n]
                y = ay[n]
                if y == wp.float64(0.0):  # the test reads c alone (t_y * 0 adds nothing)
                    if wp.abs(c) > reach[n]:
                        state = 1
                elif wp.abs(y) < wp.float64(1.0e-6):
                    slack = wp.abs(y) * far + wp.float64(1.0e-9) * (reach[n] + wp.abs(c))
                    if wp.abs(c) > reach[n] + slack:
                        state = 1
                    elif wp.abs(c) > reach[n] - slack and state == 0:
                        state = 2
                else:
                    t1 = (-reach[n] - c) / y
                    t2 = (reach[n] - c) / y
                    lo = wp.max(lo, wp.min(t1, t2))
                    hi = wp.min(hi, wp.max(t1, t2))
        if state == 1:
            continue
        j_min = start[1]
        j_max = stop[1] - 1
        if state == 2:
            tested_columns(occupied_inout, offset, origin[1], size, p[1], tx, ax, ay, reach, horizontal, i, j_min,
                           j_max, first, last)
            continue
        bound_lo = wp.float64(start[1] - 2)
        bound_hi = wp.float64(stop[1] + 1)
        jl = int(wp.ceil(wp.clamp((lo + p[1] - origin[1]) / size - wp.float64(0.5), bound_lo, bound_hi)))
        jh = int(wp.floor(wp.clamp((hi + p[1] - origin[1]) / size - wp.float64(0.5), bound_lo, bound_hi)))
        if jh < jl:  # the intervals cross (nothing a voxel inside): test the columns around them
            tested_columns(occupied_inout, offset, origin[1], size, p[1], tx, ax, ay, reach, horizontal, i,
                           wp.max(jh - 1, j_min), wp.min(jl + 1, j_max), first, last)
            continue
        mark_span(occupied_inout, offset, i, wp.max(jl + 1, j_min), wp.min(jh - 1, j_max) + 1, first, last + 1)
        tested_columns(occupied_inout, offset, origin[1], size, p[1], tx, ax, ay, reach, horizontal, i,
                       wp.max(jl - 1, j_min), wp.min(jl, j_max), first, last)
        tested_columns(occupied_inout, offset, origin[1], size, p[1], tx, ax, ay, reach, horizontal, i,
                       wp.max(jh, j_min), wp.min(jh + 1, j_max), first, last)


@wp.func
def emit(edge_out: wp.array2d(dtype=wp.int32), edge_count_out: wp.array(dtype=wp.int32), b: int, index: wp.vec3i):
    """Lists voxel `index` of primitive b for the host's per-voxel test."""
    slot = wp.atomic_add(edge_count_out, 0, 1)
    if slot < edge_out.shape[0]:
        edge_out[slot, 0] = b
        edge_out[slot, 1] = index[0]
        edge_out[slot, 2] = index[1]
        edge_out[slot, 3] = index[2]


@wp.func
def fill_run(occupied_inout: Any, offset: wp.vec3i, edge_out: wp.array2d(dtype=wp.int32),
             edge_count_out: wp.array(dtype=wp.int32), b: int, column: wp.vec3i, axis: int, k0: int, k1: int,
             origin: wp.float64, size: wp.float64, e: wp.float64, lo: wp.float64, hi: wp.float64):
    """Voxels k0 <= k < k1 along `axis` through `column` whose centres lie in [lo, hi] set; one whose
    centre lies within e voxels of an end listed instead."""
    f_lo = wp.clamp((lo - origin) / size - wp.float64(0.5), wp.float64(k0 - 2), wp.float64(k1 + 1))
    f_hi = wp.clamp((hi - origin) / size - wp.float64(0.5), wp.float64(k0 - 2), wp.float64(k1 + 1))
    in_lo = int(wp.ceil(f_lo + e))
    edge_lo = int(wp.ceil(f_lo - e))
    in_hi = int(wp.floor(f_hi - e))
    edge_hi = int(wp.floor(f_hi + e))
    index = column
    for k in range(wp.max(in_lo, k0), wp.min(in_hi, k1 - 1) + 1):
        index[axis] = k
        mark(occupied_inout, offset, index[0], index[1], index[2])
    if edge_lo < in_lo and edge_lo >= k0 and edge_lo < k1:
        index[axis] = edge_lo
        emit(edge_out, edge_count_out, b, index)
    if edge_hi > in_hi and edge_hi >= k0 and edge_hi < k1 and edge_hi != edge_lo:
        index[axis] = edge_hi
        emit(edge_out, edge_count_out, b, index)


@wp.func
def any_box(origin: wp.vec3d, size: wp.float64, half: wp.float64, offset: wp.vec3i, edge_tol: wp.float64,
            prim_in: wp.array2d(dtype=wp.float64), start: wp.vec3i, stop: wp.vec3i, a: int, occupied_inout: Any,
            edge_out: wp.array2d(dtype=wp.int32), edge_count_out: wp.array(dtype=wp.int32), b: int):
    """Box b in any orientation, column by column along axis a (its index box's longest side): the run
    of voxels between the ends of the interval its separating axes' slabs |t . axis| <= reach leave.
    An axis nearly across the column (component below 1e-5) is one test for the whole column, which is
    listed whole when that test is within float error of its reach. prim_in, start, stop as
    `upright_box`'s.
    """
    p = position_of(prim_in, b)
    rot = rotation_of(prim_in, b)
    ext = wp.vec3d(prim_in[b, 12], prim_in[b, 13], prim_in[b, 14])
    u = wp.where(a == 0, 1, 0)
    v = wp.where(a == 2, 1, 2)
    e = edge_tol / size
    inf = wp.float64(1.0e300)
    for iu in range(start[u], stop[u]):
        tu = centre(origin[u], size, iu) - p[u]
        for iv in range(start[v], stop[v]):
            tv = centre(origin[v], size, iv) - p[v]
            lo = -inf
            hi = inf
            state = int(0)  # 0: a run, 1: empty, 2: listed whole
            far = wp.max(wp.abs(centre(origin[a], size, start[a]) - p[a]),
                         wp.abs(centre(origin[a], size, stop[a] - 1) - p[a]))
            for n in range(15):
                axis = box_axis(rot, n)
                norm = wp.length(axis)
                if norm >= wp.float64(1.0e-9):
                    reach = box_reach(rot, ext, half, axis)
                    alpha = tu * axis[u] + tv * axis[v]
                    na = axis[a]
                    if wp.abs(na) >= wp.float64(1.0e-5):
                        t1 = (-reach - alpha) / na
                        t2 = (reach - alpha) / na
                        lo = wp.max(lo, wp.min(t1, t2))
                        hi = wp.min(hi, wp.max(t1, t2))
                    else:
                        slack = wp.abs(na) * far + edge_tol * norm
                        if wp.abs(alpha) > reach + slack:
                            state = 1
                        elif wp.abs(alpha) > reach - slack and state == 0:
                            state = 2
            column = wp.vec3i(0, 0, 0)
            column[u] = iu
            column[v] = iv
            if state == 2:
                for k in range(start[a], stop[a]):
                    column[a] = k
                    emit(edge_out, edge_count_out, b, column)
            elif state == 0:
                fill_run(occupied_inout, offset, edge_out, edge_count_out, b, column, a, start[a], stop[a], origin[a], size, e,
                         lo + p[a], hi + p[a])


@wp.func
def upright_round(origin: wp.vec3d, size: wp.float64, half: wp.float64, offset: wp.vec3i, edge_tol: wp.float64,
                  prim_in: wp.array2d(dtype=wp.float64), start: wp.vec3i, stop: wp.vec3i, occupied_inout: Any,
                  edge_out: wp.array2d(dtype=wp.int32), edge_count_out: wp.array(dtype=wp.int32), b: int):
    """Sphere or upright cylinder b: along each column of its index box, the voxels whose
    centres lie in [p_z - w, p_z + w] (w: the overlap region's half height there beyond `extra`, the
    cube's half side for a sphere, the half height for a cylinder) are set; edge_out rows (b, i, j, k),
    counted in edge_count_out[0], are the voxels left to the per-voxel test.

    prim_in[b]'s size columns: radius, half height (a cylinder), 1 for a sphere (0: a cylinder).
    """
    p = position_of(prim_in, b)
    rot = rotation_of(prim_in, b)
    r = prim_in[b, 12]
    extra = wp.where(prim_in[b, 14] != wp.float64(0.0), half, prim_in[b, 13])
    zero = wp.float64(0.0)
    sliver = wp.float64(1.0e-12)
    e = edge_tol / size
    for i in range(start[0], stop[0]):
        x = centre(origin[0], size, i) - p[0]
        for j in range(start[1], stop[1]):
            y = centre(origin[1], size, j) - p[1]
            rest = zero
            if prim_in[b, 14] != zero:
                gx = wp.max(wp.abs(x) - half, zero)
                gy = wp.max(wp.abs(y) - half, zero)
                rest = r * r - gx * gx - gy * gy
            else:  # within the cube's circumradius of the solid: radially, then along the axis
                u = x * rot[0, 0] + y * rot[1, 0]
                v = x * rot[0, 1] + y * rot[1, 1]
                radial = wp.sqrt(u * u + v * v) - r
                rest = wp.float64(3.0) * half * half - wp.max(radial, zero) * wp.max(radial, zero)
            if wp.abs(rest) <= sliver:
                for k in range(start[2], stop[2]):
                    emit(edge_out, edge_count_out, b, wp.vec3i(i, j, k))
                continue
            if rest < zero:
                continue
            w = wp.sqrt(rest) + extra
            fill_run(occupied_inout, offset, edge_out, edge_count_out, b, wp.vec3i(i, j, 0), 2, start[2], stop[2], origin[2],
                     size, e, p[2] - w, p[2] + w)


@wp.func
def compact(occupied_inout: wp.array3d(dtype=wp.uint8), lo: wp.vec3i, hi: wp.vec3i, block_out: wp.array2d(dtype=wp.int32),
            code_out: wp.array(dtype=wp.uint64), block_count_out: wp.array(dtype=wp.int32)):
    """A dense grid: nothing to list (block_count_out[0] = -1)."""
    block_count_out[0] = -1


@wp.func
def compact(occupied_inout: wp.array3d(dtype=wp.uint64), lo: wp.vec3i, hi: wp.vec3i,  # noqa: F811
            block_out: wp.array2d(dtype=wp.int32), code_out: wp.array(dtype=wp.uint64),
            block_count_out: wp.array(dtype=wp.int32)):
    """Packed blocks: the non-empty ones, all within blocks [lo, hi), listed in C order (block index,
    code) and cleared; block_count_out[0] = how many."""
    n = int(0)
    for i in range(lo[0], hi[0]):
        for j in range(lo[1], hi[1]):
            for k in range(lo[2], hi[2]):
                code = occupied_inout[i, j, k]
                if code != wp.uint64(0):
                    block_out[n, 0] = i
                    block_out[n, 1] = j
                    block_out[n, 2] = k
                    code_out[n] = code
                    occupied_inout[i, j, k] = wp.uint64(0)
                    n += 1
    block_count_out[0] = n


UPRIGHT_BOX, BOX, UPRIGHT_ROUND, ON_HOST = 0, 1, 2, 3  # which test a primitive takes (`test_of`)
PRIM_COLUMNS = 20  # prim_in: position (3), rotation (9, row-major), size (3), bounding half extents (3), shape code, upright


@wp.func
def test_of(prim_in: wp.array2d(dtype=wp.float64), b: int) -> int:
    """Primitive b's test: an upright box's, any box's, a sphere's or upright cylinder's; a tilted
    cylinder is left to the host."""
    kind = int(prim_in[b, 18])
    upright = prim_in[b, 19] != wp.float64(0.0)
    if kind == PRIM_BOX:
        return wp.where(upright, UPRIGHT_BOX, BOX)
    if kind == PRIM_SPHERE or upright:
        return UPRIGHT_ROUND
    return ON_HOST


@wp.func
def index_bound(origin: wp.vec3d, size: wp.float64, clip_lo: wp.vec3i, clip_hi: wp.vec3i,
                prim_in: wp.array2d(dtype=wp.float64), b: int, sign: wp.float64, extra: int) -> wp.vec3i:
    """`VoxelGrid.index_range` of primitive b's bounding box: floor((p + sign * extent - origin) / size)
    + extra per axis (the same float64 operations: the same indices), clipped to [clip_lo, clip_hi]."""
    out = wp.vec3i(0, 0, 0)
    for k in range(3):
        n = int(wp.floor((prim_in[b, k] + sign * prim_in[b, 15 + k] - origin[k]) / size)) + extra
        out[k] = wp.min(wp.max(n, clip_lo[k]), clip_hi[k])
    return out


@wp.func
def voxelize_primitives(origin: wp.vec3d, size: wp.float64, half: wp.float64, offset: wp.vec3i, edge_tol: wp.float64,
                        clip_lo: wp.vec3i, clip_hi: wp.vec3i, num_prims: int, prim_in: wp.array2d(dtype=wp.float64),
                        list_blocks: int, host_lo: wp.vec3i, host_hi: wp.vec3i, occupied_inout: Any,
                        edge_out: wp.array2d(dtype=wp.int32), edge_count_out: wp.array(dtype=wp.int32),
                        block_out: wp.array2d(dtype=wp.int32), code_out: wp.array(dtype=wp.uint64),
                        block_count_out: wp.array(dtype=wp.int32)):
    """`primitives_kernel`'s work (also `near_blocks_kernel`'s)."""
    lo = wp.vec3i(host_lo[0], host_lo[1], host_lo[2])
    hi = wp.vec3i(host_hi[0], host_hi[1], host_hi[2])
    for b in range(num_prims):
        test = test_of(prim_in, b)
        start = index_bound(origin, size, clip_lo, clip_hi, prim_in, b, wp.float64(-1.0), 0)
        stop = index_bound(origin, size, clip_lo, clip_hi, prim_in, b, wp.float64(1.0), 1)
        side = stop - start
        if test == ON_HOST or side[0] <= 0 or side[1] <= 0 or side[2] <= 0:
            continue
        for a in range(3):
            lo[a] = wp.min(lo[a], (start[a] + offset[a]) // 4)
            hi[a] = wp.max(hi[a], (stop[a] - 1 + offset[a]) // 4 + 1)
        if test == UPRIGHT_BOX:
            upright_box(origin, size, half, offset, prim_in, start, stop, occupied_inout, b)
        elif test == BOX:
            longest = int(0)  # (np.argmax: the first of equal sides)
            if side[1] > side[longest]:
                longest = 1
            if side[2] > side[longest]:
                longest = 2
            any_box(origin, size, half, offset, edge_tol, prim_in, start, stop, longest, occupied_inout, edge_out,
                    edge_count_out, b)
        else:
            upright_round(origin, size, half, offset, edge_tol, prim_in, start, stop, occupied_inout, edge_out,
                          edge_count_out, b)
    block_count_out[0] = -1
    if list_blocks != 0 and edge_count_out[0] == 0:
        compact(occupied_inout, lo, hi, block_out, code_out, block_count_out)


@wp.kernel
def primitives_kernel(
    # Model
    origin: wp.vec3d,
    size: wp.float64,
    half: wp.float64,
    offset: wp.vec3i,
    edge_tol: wp.float64,
    # In
    # voxels [clip_lo, clip_hi) of the grid (within [0, its shape]) are voxelised, the rest left empty
    clip_lo: wp.vec3i,
    clip_hi: wp.vec3i,
    num_prims: int,  # rows of prim_in in use (the host keeps it with room to spare)
    prim_in: wp.array2d(dtype=wp.float64),  # PRIM_COLUMNS per primitive (`scene.PrimitiveTable.voxel_rows`)
    list_blocks: int,
    host_lo: wp.vec3i,  # blocks [host_lo, host_hi) hold every voxel the host set before the launch
    host_hi: wp.vec3i,
    # Out
    occupied_inout: Any,
    edge_out: wp.array2d(dtype=wp.int32),
    edge_count_out: wp.array(dtype=wp.int32),
    block_out: wp.array2d(dtype=wp.int32),
    code_out: wp.array(dtype=wp.uint64),
    block_count_out: wp.array(dtype=wp.int32),
):
    """One thread: every primitive b in turn by its test (`test_of`: `upright_box`, `any_box`,
    `upright_round`) over its index box (within the clip box); edge_out rows (b, i, j, k), counted in edge_count_out[0] (also
    beyond edge_out's rows, which then hold the first ones), are the voxels left to the host's per-voxel
    test. Then, when `list_blocks` and nothing was left to the host, a packed target's non-empty blocks
    are listed and cleared (`compact`, over the blocks the primitives' index boxes and the host's box
    touch: an MBM scene's are 3-20% of the grid's); else block_count_out[0] = -1."""
    voxelize_primitives(origin, size, half, offset, edge_tol, clip_lo, clip_hi, num_prims, prim_in, list_blocks,
                        host_lo, host_hi, occupied_inout, edge_out, edge_count_out, block_out, code_out, block_count_out)


@wp.func
def near_blocks(grid: BlockGrid, num_prims: int, prim_in: wp.array2d(dtype=wp.float64), near: wp.float64,
                point_in: wp.array(dtype=wp.vec3), num_points: int, occupied_inout: wp.array3d(dtype=wp.uint64),
                edge_out: wp.array2d(dtype=wp.int32), edge_count: wp.array(dtype=wp.int32),
                block_index: wp.array2d(dtype=wp.int32), key_out: wp.array2d(dtype=wp.int64),
                code_out: wp.array(dtype=wp.uint64), count_out: wp.array(dtype=wp.int32)):
    """`near_blocks_kernel`'s work (also inside `primitives.goal_blocks_kernel`)."""
    size, offset, voxel0, shape = grid.size, grid.offset, grid.voxel0, grid.shape
    side_m = wp.float64(4) * size
    lo = wp.vec3i(0, 0, 0)
    hi = wp.vec3i(0, 0, 0)
    for a in range(3):
        low = wp.float64(point_in[0][a])
        high = low
        for p in range(1, num_points):
            v = wp.float64(point_in[p][a])
            low = wp.min(low, v)
            high = wp.max(high, v)
        b0 = int(wp.ceil((low - near) / side_m - wp.float64(0.5)))
        b1 = int(wp.floor((high + near) / side_m - wp.float64(0.5))) + 1
        lo[a] = wp.min(wp.max(b0 * 4 - voxel0[a], 0), shape[a])
        hi[a] = wp.min(wp.max(b1 * 4 - voxel0[a], 0), shape[a])
    edge_count[0] = 0
    empty = wp.vec3i(occupied_inout.shape[0], occupied_inout.shape[1], occupied_inout.shape[2])
    voxelize_primitives(grid.origin, size, grid.half, offset, grid.edge_tol, lo, hi, num_prims, prim_in, 1, empty,
                        wp.vec3i(0, 0, 0), occupied_inout, edge_out, edge_count, block_index, code_out,
                        count_out)
    if count_out[0] < 0:  # (not listed, so not cleared: every block the clip box reaches)
        for i in range((lo[0] + offset[0]) // 4, (hi[0] - 1 + offset[0]) // 4 + 1):
            for j in range((lo[1] + offset[1]) // 4, (hi[1] - 1 + offset[1]) // 4 + 1):
                for k in range((lo[2] + offset[2]) // 4, (hi[2] - 1 + offset[2]) // 4 + 1):
                    occupied_inout[i, j, k] = wp.uint64(0)
        return
    for n in range(count_out[0]):
        for a in range(3):
            key_out[n, a] = wp.int64(block_index[n, a] + grid.first[a])


@wp.kernel
def near_blocks_kernel(
    # Model
    grid: BlockGrid,
    # In
    num_prims: int,
    prim_in: wp.array2d(dtype=wp.float64),
    near: wp.float64,  # the blocks voxelised: those whose centre may lie within `near` of a point
    point_in: wp.array(dtype=wp.vec3),
    num_points: int,
    # In/Out (all zero before and after)
    occupied_inout: wp.array3d(dtype=wp.uint64),
    # Scratch (block_index: a row per block of occupied_inout)
    edge_out: wp.array2d(dtype=wp.int32),
    edge_count: wp.array(dtype=wp.int32),
    block_index: wp.array2d(dtype=wp.int32),
    # Out
    key_out: wp.array2d(dtype=wp.int64),
    code_out: wp.array(dtype=wp.uint64),
    count_out: wp.array(dtype=wp.int32),  # [0]: blocks listed (-1: voxels left to the host, the blocks cleared)
):
    """One thread: the packed blocks whose centre may lie within `near` of one of point_in[:num_points],
    voxelised (`primitives_kernel`'s work, clipped to them), listed with their lattice keys and codes in C
    order, and cleared (`PackedOccupancy.near_points`). A primitive that leaves voxels to the host's
    per-voxel test gives count_out[0] = -1, the blocks cleared (the caller voxelises on the host)."""
    near_blocks(grid, num_prims, prim_in, near, point_in, num_points, occupied_inout, edge_out, edge_count, block_index,
                key_out, code_out, count_out)


# Both targets: a dense grid of bytes (OccupancyGrid) and packed 4^3 blocks (PackedOccupancy). Launch
# these (by target dtype): a generic kernel's launch would infer its overload every time (~0.1 ms).
KERNELS = {target: wp.overload(primitives_kernel, {"occupied_inout": wp.array3d(dtype=target)})
           for target in (wp.uint8, wp.uint64)}
