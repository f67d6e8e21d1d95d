"""Path shortcutting inside one kernel launch (one thread per path).

Host-driven shortcutting needs a launch per greedy step and per random round, and checks every
candidate edge; here the loop runs where the edges are checked, so it can stop at the first visible
waypoint and test random shortcuts in order of decreasing gain. New edges are checked at the dense
validation spacing (no sphere centre moves more than `max_motion` between checked configurations,
by the robot's lever-arm bound). With verification on, the kernel then checks the remaining edges
(the planner's, checked only at its coarser resolution, and the pieces of split edges) at the same
spacing, so every edge of the returned path has been checked densely: the planner's dense
re-validation costs no second pass over the path. In coarse mode shortcuts are tried at a stride of
the dense configurations and the accepted ones are verified at the other dense configurations at
the end (a failed verification means: run again without coarse mode, unless the edge found in
collision is one of the input's, `failed_out`: the coarse pass could not replace it, and a dense pass,
whose jumps the coarse one would all have accepted, rarely does). Before edges are checked one
by one, one point of each candidate edge is tested, all of them in one batch: on the CPU a batch
fills SIMD blocks that single edge checks, most of which fail early, leave mostly idle.
"""

import warp as wp

from .collide import config_valid, segment_free, simd_fits, simd_states_valid
from .fk import dist_rows, interpolate_rows
from .types import EnvArrays, RobotArrays

wp.set_module_options({"enable_backward": False})

# Layout of `meta_in`.
META_WAYPOINTS = wp.constant(0)
META_ROUNDS = wp.constant(1)
META_CANDIDATES = wp.constant(2)
META_SEED = wp.constant(3)
META_VERIFY = wp.constant(4)
META_COARSE = wp.constant(5)  # 1: try shortcuts at COARSE_STRIDE x the dense spacing first
# Coarse checks test every COARSE_STRIDE-th dense configuration (and the far end): a subset of the
# dense configurations, so whatever the coarse pass rejects, the dense one would have too.
COARSE_STRIDE = wp.constant(4)
MIN_GAIN = wp.constant(1.0e-6)
# `dense_out` per path row k: how edge k -> k+1 has been checked so far.
EDGE_UNCHECKED = wp.constant(0)  # not at the dense spacing: a piece of a split shortcut
EDGE_DENSE = wp.constant(1)  # at every dense configuration
EDGE_STRIDED = wp.constant(2)  # at every COARSE_STRIDE-th dense configuration and the far end
EDGE_INPUT = wp.constant(3)  # not at the dense spacing: an edge of the input path, or a piece of one
VERIFY_BATCH = wp.constant(64)  # configurations verification tests at once (probe rows)


@wp.func
def dense_steps(lever: wp.array(dtype=float), a_in: wp.array2d(dtype=float), a_row: int,
                b_in: wp.array2d(dtype=float), b_row: int, max_motion: float, dof: int) -> int:
    """Intervals such that no sphere centre moves more than max_motion between checks: the rule of
    `planning.validate.densify`, so a verified path passes `validate_path` at the same points."""
    motion = float(0.0)
    for j in range(dof):
        motion += lever[j] * wp.abs(b_in[b_row, j] - a_in[a_row, j])
    return wp.max(1, int(wp.ceil(motion / max_motion)))


@wp.func
def visible(robot: RobotArrays, env: EnvArrays, lever: wp.array(dtype=float), max_motion: float, coarse: bool,
            a_in: wp.array2d(dtype=float), a_row: int, b_in: wp.array2d(dtype=float), b_row: int,
            check_a: bool, q_scratch: wp.array2d(dtype=float), link_pose: wp.array2d(dtype=wp.transform),
            sphere_world: wp.array2d(dtype=wp.vec3), checks_inout: wp.array(dtype=wp.int32)) -> bool:
    """Edge a -> b free at the dense points k / n (coarse: k = 0, S, 2S, ... and n; q_scratch row 1)."""
    steps = dense_steps(lever, a_in, a_row, b_in, b_row, max_motion, robot.dof)
    strided = steps // COARSE_STRIDE
    if not coarse or strided == 0:
        return segment_free(robot, env, 0, a_in, a_row, b_in, b_row, steps, check_a,
                            q_scratch, 0, link_pose, sphere_world, 0, checks_inout, 0)
    if steps % COARSE_STRIDE != 0:  # the far end is not on the stride: check it on its own
        if not segment_free(robot, env, 0, a_in, a_row, b_in, b_row, 1, False,
                            q_scratch, 0, link_pose, sphere_world, 0, checks_inout, 0):
            return False
    interpolate_rows(a_in, a_row, b_in, b_row, float(strided * COARSE_STRIDE) / float(steps), robot.dof,
                     q_scratch, 1)
    return segment_free(robot, env, 0, a_in, a_row, q_scratch, 1, strided, check_a,
                        q_scratch, 0, link_pose, sphere_world, 0, checks_inout, 0)


@wp.func
def probe_fraction(steps: int, coarse: bool) -> float:
    """A point that `visible` checks on an edge of `steps` dense intervals: the middle one of its set."""
    k = steps // 2
    if coarse and steps // COARSE_STRIDE > 0:
        k = COARSE_STRIDE * (steps // COARSE_STRIDE // 2)
    return float(k) / float(steps)


@wp.func
def rows_valid(robot: RobotArrays, env: EnvArrays, q_in: wp.array2d(dtype=float), count: int,
               link_pose: wp.array2d(dtype=wp.transform), sphere_world: wp.array2d(dtype=wp.vec3),
               valid_out: wp.array(dtype=wp.int32), checks_inout: wp.array(dtype=wp.int32)):
    """valid_out[r] for rows 0 .. count - 1 of q_in (SIMD blocks of 8 on the CPU)."""
    if simd_fits(robot, env):
        for r0 in range(0, count, 8):
            simd_states_valid(robot, env, 0, q_in, r0, valid_out)
    else:
        for r in range(count):
            valid_out[r] = wp.where(config_valid(robot, env, 0, q_in, r, 0, link_pose, sphere_world), 1, 0)
    checks_inout[0] = checks_inout[0] + count


@wp.func
def verify_edges(robot: RobotArrays, env: EnvArrays, lever: wp.array(dtype=float), max_motion: float,
                 path: wp.array2d(dtype=float), n: int, dense: wp.array(dtype=wp.int32),
                 probe: wp.array2d(dtype=float), probe_valid: wp.array(dtype=wp.int32),
                 link_pose: wp.array2d(dtype=wp.transform), sphere_world: wp.array2d(dtype=wp.vec3),
                 probe_edge: wp.array(dtype=wp.int32), checks_inout: wp.array(dtype=wp.int32)) -> int:
    """Check the dense configurations of every edge not yet checked at them, VERIFY_BATCH at a time
    across edges (no part-filled SIMD block per edge); a strided edge skips the points it was checked at.
    -> -1 if all are free, else the row of the (first) edge found in collision.

    Waypoints are checked as the far ends of their edges (the first one is the start).
    """
    failed = int(-1)
    count = int(0)
    k = int(0)
    while failed < 0 and k < n - 1:
        if dense[k] != EDGE_DENSE:
            steps = dense_steps(lever, path, k, path, k + 1, max_motion, robot.dof)
            strided = dense[k] == EDGE_STRIDED and steps >= COARSE_STRIDE
            i = int(1)
            while failed < 0 and i <= steps:
                if not (strided and (i % COARSE_STRIDE == 0 or i == steps)):
                    interpolate_rows(path, k, path, k + 1, float(i) / float(steps), robot.dof, probe, count)
                    probe_edge[count] = k
                    count += 1
                    if count == VERIFY_BATCH:
                        failed = first_invalid(robot, env, probe, count, probe_edge, link_pose, sphere_world,
                                               probe_valid, checks_inout)
                        count = 0
                i += 1
        k += 1
    if failed < 0 and count > 0:
        failed = first_invalid(robot, env, probe, count, probe_edge, link_pose, sphere_world, probe_valid,
                               checks_inout)
    return failed


@wp.func
def first_invalid(robot: RobotArrays, env: EnvArrays, q_in: wp.array2d(dtype=float), count: int,
                  row_edge: wp.array(dtype=wp.int32), link_pose: wp.array2d(dtype=wp.transform),
                  sphere_world: wp.array2d(dtype=wp.vec3), valid_out: wp.array(dtype=wp.int32),
                  checks_inout: wp.array(dtype=wp.int32)) -> int:
    """-1 if rows 0 .. count - 1 of q_in are valid, else row_edge of the first invalid one."""
    rows_valid(robot, env, q_in, count, link_pose, sphere_world, valid_out, checks_inout)
    for r in range(count):
        if valid_out[r] == 0:
            return row_edge[r]
    return -1


@wp.func
def point_on_path(path: wp.array2d(dtype=float), cum: wp.array(dtype=float), n: int, s: float, dof: int,
                  q_out: wp.array2d(dtype=float), out_row: int) -> int:
    """q_out[out_row] = the point at arc length s; returns its segment (last one at the end)."""
    k = int(0)
    while k < n - 2 and cum[k + 1] <= s:
        k += 1
    seg = cum[k + 1] - cum[k]
    t = float(0.0)
    if seg > 0.0:
        t = wp.clamp((s - cum[k]) / seg, 0.0, 1.0)
    for j in range(dof):
        q_out[out_row, j] = path[k, j] + t * (path[k + 1, j] - path[k, j])
    return k


@wp.kernel
def shortcut_kernel(
    # Model
    robot: RobotArrays,
    env: EnvArrays,
    lever: wp.array(dtype=float),  # per joint: bound on any sphere's motion per unit of that joint
    max_motion: float,  # the dense spacing (m) every returned edge is verified at
    # In
    path_in: wp.array2d(dtype=float),
    meta_in: wp.array(dtype=wp.int32),  # waypoints, rounds, candidates per round, seed, verify, coarse
    # Scratch
    cum: wp.array(dtype=float),  # arc length at each waypoint
    cand_s: wp.array2d(dtype=float),  # per candidate: arc lengths of its two ends
    cand_gain: wp.array(dtype=float),
    probe: wp.array2d(dtype=float),  # configurations tested in one batch (rows >= candidates, VERIFY_BATCH)
    probe_cand: wp.array(dtype=wp.int32),  # a probe row's candidate (in verification: its edge)
    probe_valid: wp.array(dtype=wp.int32),
    ends: wp.array2d(dtype=float),  # the tested shortcut's two end configurations
    q_scratch: wp.array2d(dtype=float),
    link_pose: wp.array2d(dtype=wp.transform),
    sphere_world: wp.array2d(dtype=wp.vec3),
    # Out
    path_out: wp.array2d(dtype=float),  # room for waypoints + rounds rows
    dense_out: wp.array(dtype=wp.int32),  # per row k: EDGE_UNCHECKED, EDGE_DENSE, EDGE_STRIDED or EDGE_INPUT
    waypoints_out: wp.array(dtype=wp.int32),
    verified_out: wp.array(dtype=wp.int32),  # 1: every edge checked densely and free
    failed_out: wp.array(dtype=wp.int32),  # the row of the edge verification found in collision, else -1
    # In/Out
    checks_inout: wp.array(dtype=wp.int32),  # configurations checked (added to row 0)
):
    """Greedy vertex shortcutting, then OMPL-style partial shortcuts between random path points.

    Greedy: from each kept waypoint jump to the farthest waypoint it sees. Each random round draws
    `candidates` pairs of arc lengths and splices in the visible one of largest gain (the same choice
    as testing them all). One point of each candidate's check set is tested first, all of them in one
    batch (SIMD blocks of 8 on the CPU): most high-gain candidates cut through an obstacle, and a
    whole edge check costs at least a block each. Waypoints are valid configurations,
    so only the far end of a greedy edge is checked again. Shortcuts tried at a coarser spacing than
    `max_motion` are accepted only provisionally: verification re-checks them densely.
    """
    dof = robot.dof
    coarse = meta_in[META_COARSE] != 0
    n_in = meta_in[META_WAYPOINTS]
    for j in range(dof):
        path_out[0, j] = path_in[0, j]
    n = int(1)
    i = int(0)
    while i < n_in - 1:
        nxt = i + 1
        for far in range(i + 2, n_in):  # probe row far - i - 2
            steps = dense_steps(lever, path_in, i, path_in, far, max_motion, dof)
            interpolate_rows(path_in, i, path_in, far, probe_fraction(steps, coarse), dof, probe, far - i - 2)
        rows_valid(robot, env, probe, n_in - i - 2, link_pose, sphere_world, probe_valid, checks_inout)
        far = n_in - 1
        while far > i + 1:
            if probe_valid[far - i - 2] != 0 and visible(robot, env, lever, max_motion, coarse, path_in, i, path_in,
                                                          far, False, q_scratch, link_pose, sphere_world, checks_inout):
                nxt = far
                far = i
            far -= 1
        dense_out[n - 1] = EDGE_INPUT
        if nxt > i + 1:
            dense_out[n - 1] = wp.where(coarse, EDGE_STRIDED, EDGE_DENSE)
        for j in range(dof):
            path_out[n, j] = path_in[nxt, j]
        n += 1
        i = nxt

    state = wp.rand_init(meta_in[META_SEED])
    candidates = meta_in[META_CANDIDATES]
    for _round in range(meta_in[META_ROUNDS]):
        if n < 3:
            break
        cum[0] = 0.0
        for k in range(n - 1):
            cum[k + 1] = cum[k] + dist_rows(path_out, k, path_out, k + 1, dof)
        total = cum[n - 1]
        if total <= 0.0:
            break
        probes = int(0)
        for c in range(candidates):
            u = wp.randf(state) * total
            v = wp.randf(state) * total
            sa = wp.min(u, v)
            sb = wp.max(u, v)
            cand_s[c, 0] = sa
            cand_s[c, 1] = sb
            ia = point_on_path(path_out, cum, n, sa, dof, ends, 0)
            ib = point_on_path(path_out, cum, n, sb, dof, ends, 1)
            cand_gain[c] = -1.0
            if ib > ia:  # points on the same segment gain nothing
                cand_gain[c] = (sb - sa) - dist_rows(ends, 0, ends, 1, dof)
            if cand_gain[c] > MIN_GAIN:
                steps = dense_steps(lever, ends, 0, ends, 1, max_motion, dof)
                interpolate_rows(ends, 0, ends, 1, probe_fraction(steps, coarse), dof, probe, probes)
                probe_cand[probes] = c
                probes += 1
        rows_valid(robot, env, probe, probes, link_pose, sphere_world, probe_valid, checks_inout)
        for r in range(probes):
            if probe_valid[r] == 0:
                cand_gain[probe_cand[r]] = -1.0  # visible() would find this point in collision
        done = bool(False)
        while not done:
            best = int(-1)
            for c in range(candidates):
                if cand_gain[c] > MIN_GAIN and (best < 0 or cand_gain[c] > cand_gain[best]):
                    best = c
            if best < 0:
                done = True
            else:
                cand_gain[best] = -1.0
                ia = point_on_path(path_out, cum, n, cand_s[best, 0], dof, ends, 0)
                ib = point_on_path(path_out, cum, n, cand_s[best, 1], dof, ends, 1)
                if visible(robot, env, lever, max_motion, coarse, ends, 0, ends, 1, True, q_scratch, link_pose,
                           sphere_world, checks_inout):
                    # path[:ia + 1] + [qa, qb] + path[ib + 1:]; the tail moves by ia + 2 - ib <= 1 rows.
                    piece_a = wp.where(dense_out[ia] == EDGE_INPUT, EDGE_INPUT, EDGE_UNCHECKED)
                    piece_b = wp.where(dense_out[ib] == EDGE_INPUT, EDGE_INPUT, EDGE_UNCHECKED)
                    shift = ia + 2 - ib
                    tail = n - (ib + 1)
                    if shift > 0:
                        for t in range(tail):
                            r = ib + tail - t
                            dense_out[r + shift] = dense_out[r]
                            for j in range(dof):
                                path_out[r + shift, j] = path_out[r, j]
                    elif shift < 0:
                        for t in range(tail):
                            r = ib + 1 + t
                            dense_out[r + shift] = dense_out[r]
                            for j in range(dof):
                                path_out[r + shift, j] = path_out[r, j]
                    for j in range(dof):
                        path_out[ia + 1, j] = ends[0, j]
                        path_out[ia + 2, j] = ends[1, j]
                    # The split edges' pieces are re-checked at their own spacing in verification.
                    dense_out[ia] = piece_a
                    dense_out[ia + 1] = wp.where(coarse, EDGE_STRIDED, EDGE_DENSE)
                    dense_out[ia + 2] = piece_b
                    n += shift
                    done = True
    verified = int(meta_in[META_VERIFY])
    failed = int(-1)
    if verified == 1:
        failed = verify_edges(robot, env, lever, max_motion, path_out, n, dense_out, probe, probe_valid,
                              link_pose, sphere_world, probe_cand, checks_inout)
        verified = wp.where(failed < 0, 1, 0)
    waypoints_out[0] = n
    verified_out[0] = verified
    failed_out[0] = failed
