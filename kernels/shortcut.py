"""Path shortcutting inside one kernel launch (one thread per path).

Host-driven shortcutting needs a launch per greedy step and per random round, and checks every
candidate edge; here the loop runs where the edges are checked, so it can stop at the first visible
waypoint and test random shortcuts in order of decreasing gain. New edges are checked at the dense
validation spacing (no sphere centre moves more than `max_motion` between checked configurations,
by the robot's lever-arm bound). With verification on, the kernel then checks the remaining edges
(the planner's, checked only at its coarser resolution, and the pieces of split edges) at the same
spacing, so every edge of the returned path has been checked densely: the planner's dense
re-validation costs no second pass over the path. In coarse mode shortcuts are tried at a stride of
the dense configurations and the accepted ones are verified densely at the end too (a failed
verification means: run again without coarse mode).
"""

import warp as wp

from .collide import EnvArrays, segment_free
from .fk import RobotArrays, dist_rows, interpolate_rows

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
            sphere_world: wp.array2d(dtype=wp.vec3), checks_out: wp.array(dtype=wp.int32)) -> bool:
    """Edge a -> b free at the dense points k / n (coarse: k = 0, S, 2S, ... and n; q_scratch row 1)."""
    steps = dense_steps(lever, a_in, a_row, b_in, b_row, max_motion, robot.dof)
    strided = steps // COARSE_STRIDE
    if not coarse or strided == 0:
        return segment_free(robot, env, 0, a_in, a_row, b_in, b_row, steps, check_a,
                            q_scratch, 0, link_pose, sphere_world, 0, checks_out, 0)
    if steps % COARSE_STRIDE != 0:  # the far end is not on the stride: check it on its own
        if not segment_free(robot, env, 0, a_in, a_row, b_in, b_row, 1, False,
                            q_scratch, 0, link_pose, sphere_world, 0, checks_out, 0):
            return False
    interpolate_rows(a_in, a_row, b_in, b_row, float(strided * COARSE_STRIDE) / float(steps), robot.dof,
                     q_scratch, 1)
    return segment_free(robot, env, 0, a_in, a_row, q_scratch, 1, strided, check_a,
                        q_scratch, 0, link_pose, sphere_world, 0, checks_out, 0)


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
    ends: wp.array2d(dtype=float),  # the tested shortcut's two end configurations
    q_scratch: wp.array2d(dtype=float),
    link_pose: wp.array2d(dtype=wp.transform),
    sphere_world: wp.array2d(dtype=wp.vec3),
    # Out
    path_out: wp.array2d(dtype=float),  # room for waypoints + rounds rows
    dense_out: wp.array(dtype=wp.int32),  # per row k: edge k -> k+1 checked at the dense spacing
    waypoints_out: wp.array(dtype=wp.int32),
    verified_out: wp.array(dtype=wp.int32),  # 1: every edge checked densely and free
    checks_out: wp.array(dtype=wp.int32),
):
    """Greedy vertex shortcutting, then OMPL-style partial shortcuts between random path points.

    Greedy: from each kept waypoint jump to the farthest waypoint it sees. Each random round draws
    `candidates` pairs of arc lengths and splices in the visible one of largest gain (the same choice
    as testing them all, usually after one or two edge checks). Waypoints are valid configurations,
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
        far = n_in - 1
        while far > i + 1:
            if visible(robot, env, lever, max_motion, coarse, path_in, i, path_in, far, False, q_scratch, link_pose,
                       sphere_world, checks_out):
                nxt = far
                far = i
            far -= 1
        dense_out[n - 1] = int(nxt > i + 1 and not coarse)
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
                           sphere_world, checks_out):
                    # path[:ia + 1] + [qa, qb] + path[ib + 1:]; the tail moves by ia + 2 - ib <= 1 rows.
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
                    dense_out[ia] = 0
                    dense_out[ia + 1] = int(not coarse)
                    dense_out[ia + 2] = 0
                    n += shift
                    done = True
    verified = int(meta_in[META_VERIFY])
    k = int(0)
    while verified == 1 and k < n - 1:
        if dense_out[k] == 0 and not visible(robot, env, lever, max_motion, False, path_out, k, path_out, k + 1,
                                             False, q_scratch, link_pose, sphere_world, checks_out):
            verified = 0
        k += 1
    waypoints_out[0] = n
    verified_out[0] = verified
