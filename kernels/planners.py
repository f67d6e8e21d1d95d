"""Whole planning loops inside Warp kernels: RRT-Connect and bidirectional EST.

One thread runs one planner instance (instance b plans in environment `env_in[b]`). A launch runs
up to `iterations_in[0]` iterations and returns, so the host can honour a termination condition; trees,
random state and statistics live in arrays that persist between launches.

Trees (`types.TreeArrays`): instance b owns two trees (0 rooted at the start, 1 at the goal) of up
to N nodes each; node i of tree t sits in row `(2 b + t) N + i` of `nodes`.
"""

import warp as wp

from .collide import segment_free
from .fk import dist2_rows, dist_rows, fk_links, interpolate_rows
from .raycast import blocked_count
from .sampling import sample_listed, sample_near, sample_state, select_nearest_center, uniform01
from .simd_scan import column_scan
from .types import EXPERIENCE_CONNECT, EnvArrays, PlannerParams, RobotArrays, SamplerArrays, TreeArrays

wp.set_module_options({"enable_backward": False})

STATUS_RUNNING = wp.constant(0)
STATUS_SOLVED = wp.constant(1)
STATUS_FULL = wp.constant(2)
STATUS_STOPPED = wp.constant(3)  # set by the host: another instance solved the same problem
STATUS_INVALID_ENDPOINTS = wp.constant(4)  # set by the reset: the start or the goal is not valid
# Below this many nodes a linear scan beats the kd-tree (8 dimensions, cache-friendly rows).
KD_MIN_NODES = wp.constant(192)

NO_DOMAIN = wp.constant(1.0e30)  # RRT-Connect: a node's dynamic-domain radius before it is first blocked

# Columns of the per-instance statistics table.
STAT_ITERATIONS = wp.constant(0)
STAT_MIXTURE = wp.constant(1)
STAT_UNIFORM = wp.constant(2)
NUM_STATS = 3  # collision checks are counted in their own array (`checks`)


@wp.func
def tree_row(params: PlannerParams, b: int, t: int, i: int) -> int:
    return (2 * b + t) * params.max_nodes + i


@wp.func
def dist2_row_work(trees: TreeArrays, row: int, target_row: int, dof: int) -> float:
    """Squared distance from node `row` to work[target_row]."""
    return dist2_rows(trees.nodes, row, trees.work, target_row, dof)


@wp.func
def domain_after_block(params: PlannerParams, radius: float) -> float:
    """Dynamic domain: a node's radius after a blocked extension (VAMP's rule)."""
    if radius >= NO_DOMAIN:
        return params.dd_radius
    return wp.max(radius * (1.0 - params.dd_alpha), params.dd_min_radius)


@wp.func
def retreat_applies(params: PlannerParams, radius: float, step: float) -> bool:
    """After a blocked extension of `step` from a node with this (updated) radius: retry shorter?

    A node whose domain has shrunk below the range or to its floor has been blocked thousands of
    times (a goal deep in a shelf); a shorter step escapes where the long ones collide.
    """
    stuck = radius < params.range or radius <= params.dd_min_radius
    return params.retreat > 0.0 and stuck and step * params.retreat >= params.resolution


# --------------------------------------------------------------------------- CPU SIMD scans
# Nodes are also stored by column (`TreeArrays.node_columns`) for these scans (kernels/simd_scan.py).
@wp.func_native(column_scan("-1", r"""vf best = 1.0e30f;
vi best_i = -1;
for (int i = 0; i < n; i += 8) {
{distance}    vi better = (d > exclude_d2) & (d < best) & (idx < n);
    best = better ? d : best;
    best_i = better ? idx : best_i;
}
// The nearest of the lanes' bests, the lowest index among equally near ones; -1 when no lane found one.
const float nearest = __builtin_reduce_min(best);
wp::index(d2_out, d2_row) = nearest;
if (!(nearest < 1.0e30f)) return -1;
return __builtin_reduce_min((best == nearest) ? best_i : 0x7fffffff);
"""))
def simd_nearest_column(columns: wp.array2d(dtype=float), column_row: int, n: int, work: wp.array2d(dtype=float),
                        target_row: int, exclude_d2: float, dof: int, d2_out: wp.array(dtype=float),
                        d2_row: int) -> int:
    """Index (< n) of the node nearest to work[target_row] with squared distance > exclude_d2, -1 if none:
    8 nodes per step over the column layout (the first of equally near nodes, as a linear scan). Its
    squared distance goes to d2_out[d2_row]."""
    ...


@wp.func_native(column_scan("0.0f", r"""int count = 0;
float delta = 0.0f;
for (int i = 0; i < n; i += 8) {
{distance}    vi hit = (d <= r2) & (idx < n) & (idx != skip);
    if (!__builtin_reduce_or(hit)) continue;
    for (int w = 0; w < 8; ++w) {
        if (!hit[w]) continue;
        float& value = wp::index(node_value, base_row + i + w);
        delta += 1.0f / (value + 2.0f) - 1.0f / (value + 1.0f);
        value += 1.0f;
        ++count;
    }
}
wp::index(node_value, base_row + skip) = (float)count;
return delta + 1.0f / ((float)count + 1.0f);
"""))
def simd_count_neighbors(columns: wp.array2d(dtype=float), column_row: int, n: int, work: wp.array2d(dtype=float),
                         target_row: int, r2: float, skip: int, node_value: wp.array(dtype=float),
                         base_row: int, dof: int) -> float:
    """`count_neighbors_and_update` by a SIMD scan of the column layout (node `skip` is the new one)."""
    ...


@wp.func_native(r"""
#if defined(__CUDA_ARCH__)
return n - 1;
#else
typedef float vf __attribute__((ext_vector_type(8)));
typedef int vi __attribute__((ext_vector_type(8)));
const vi lane = {0, 1, 2, 3, 4, 5, 6, 7};
const float* value = &wp::index(node_value, base_row);
float acc = 0.0f;
for (int i = 0; i < n; i += 8) {
    vf v;
    __builtin_memcpy(&v, value + i, sizeof(vf));
    vf w = 1.0f / (v + 1.0f);
    w = (lane + i < n) ? w : 0.0f;
    float block = ((w[0] + w[1]) + (w[2] + w[3])) + ((w[4] + w[5]) + (w[6] + w[7]));
    if (acc + block >= u) {
        for (int k = 0; k < 8 && i + k < n; ++k) {
            acc += w[k];
            if (acc >= u) return i + k;
        }
    }
    acc += block;
}
return n - 1;
#endif
""")
def simd_weighted_choice(node_value: wp.array(dtype=float), base_row: int, n: int, u: float) -> int:
    """BiEST's node choice (probability proportional to 1 / (1 + neighbours)) by 8-node blocks: the
    first node where the running weight reaches u. Reads up to 7 values past the tree's last node."""
    ...


@wp.func
def nearest_beyond(params: PlannerParams, trees: TreeArrays, b: int, t: int, target_row: int, exclude_d2: float,
                   dof: int) -> int:
    """Row of tree t's node nearest to work[target_row] among those with squared distance > exclude_d2
    (-1 if none; the squared distance goes to trees.nearest_d2[b]). Linear scan for small trees, else a
    kd-tree search that bounds each subtree by the query's full distance to the subtree's cell (Arya &
    Mount's incremental distance), which prunes far better in 8 dimensions than the distance to the last
    splitting plane alone."""
    best = float(1.0e30)
    best_row = int(-1)
    base = tree_row(params, b, t, 0)
    n = trees.count[b, t]
    if params.simd_scan != 0:
        i = simd_nearest_column(trees.node_columns, (2 * b + t) * dof, n, trees.work, target_row, exclude_d2, dof,
                                trees.nearest_d2, b)
        return wp.where(i >= 0, base + i, -1)
    depth_limit = trees.kd_stack.shape[1] - 2
    sp = int(0)
    if n >= KD_MIN_NODES:
        trees.kd_stack[b, 0] = base
        trees.kd_bound[b, 0] = 0.0
        for j in range(dof):
            trees.kd_offset[b, 0, j] = 0.0
        sp = 1
    else:
        for i in range(n):
            d = dist2_row_work(trees, base + i, target_row, dof)
            if d > exclude_d2 and d < best:
                best = d
                best_row = base + i
    while sp > 0:
        sp -= 1
        node = trees.kd_stack[b, sp]
        bound = trees.kd_bound[b, sp]
        if bound >= best:
            continue
        d = dist2_row_work(trees, node, target_row, dof)
        if d > exclude_d2 and d < best:
            best = d
            best_row = node
        k = trees.kd_dim[node]
        diff = trees.work[target_row, k] - trees.nodes[node, k]
        near = trees.kd_right[node]
        far = trees.kd_left[node]
        if diff < 0.0:
            near = trees.kd_left[node]
            far = trees.kd_right[node]
        if sp >= depth_limit:  # deeper than the stack: finish with an exact scan
            sp = 0
            for i in range(n):
                d2 = dist2_row_work(trees, base + i, target_row, dof)
                if d2 > exclude_d2 and d2 < best:
                    best = d2
                    best_row = base + i
        else:
            # Slot sp still holds this node's cell offsets: the near child inherits them (copied to
            # sp + 1, popped first); the far child's cell is offset by `diff` along k.
            old = trees.kd_offset[b, sp, k]
            far_bound = bound - old * old + diff * diff
            if far >= 0 and far_bound < best:
                if near >= 0:
                    for j in range(dof):
                        trees.kd_offset[b, sp + 1, j] = trees.kd_offset[b, sp, j]
                    trees.kd_stack[b, sp + 1] = near
                    trees.kd_bound[b, sp + 1] = bound
                trees.kd_offset[b, sp, k] = diff
                trees.kd_stack[b, sp] = far
                trees.kd_bound[b, sp] = far_bound
                sp += 1
                if near >= 0:
                    sp += 1
            elif near >= 0:
                trees.kd_stack[b, sp] = near
                trees.kd_bound[b, sp] = bound
                sp += 1
    trees.nearest_d2[b] = best
    return best_row


@wp.func
def nearest_node(params: PlannerParams, trees: TreeArrays, b: int, t: int, target_row: int, dof: int) -> int:
    """Row of tree t's node nearest to work[target_row]."""
    return nearest_beyond(params, trees, b, t, target_row, -1.0, dof)


@wp.func
def kd_insert(params: PlannerParams, trees: TreeArrays, b: int, t: int, row: int, dof: int):
    trees.kd_left[row] = -1
    trees.kd_right[row] = -1
    node = tree_row(params, b, t, 0)
    while True:
        k = trees.kd_dim[node]
        if trees.nodes[row, k] < trees.nodes[node, k]:
            if trees.kd_left[node] < 0:
                trees.kd_left[node] = row
                break
            node = trees.kd_left[node]
        else:
            if trees.kd_right[node] < 0:
                trees.kd_right[node] = row
                break
            node = trees.kd_right[node]
    trees.kd_dim[row] = (trees.kd_dim[node] + 1) % dof


@wp.func
def add_node(params: PlannerParams, trees: TreeArrays, b: int, t: int, src_row: int, parent_row: int,
             value: float, dof: int) -> int:
    """Append work[src_row] to tree t; returns its row, or -1 when the tree is full."""
    n = trees.count[b, t]
    if n >= params.max_nodes:
        return -1
    row = tree_row(params, b, t, n)
    for j in range(dof):
        trees.nodes[row, j] = trees.work[src_row, j]
    if params.simd_scan != 0:
        for j in range(dof):
            trees.node_columns[(2 * b + t) * dof + j, n] = trees.work[src_row, j]
    trees.parent[row] = parent_row
    trees.node_value[row] = value
    trees.count[b, t] = n + 1
    if params.simd_scan == 0:
        kd_insert(params, trees, b, t, row, dof)
    return row


@wp.func
def steer(trees: TreeArrays, from_row: int, to_row: int, out_row: int, max_len: float, dof: int) -> float:
    """work[out_row] = the point at most max_len from nodes[from_row] towards work[to_row]."""
    d = dist_rows(trees.work, to_row, trees.nodes, from_row, dof)
    t = float(1.0)
    if d > max_len:
        t = max_len / d
    interpolate_rows(trees.nodes, from_row, trees.work, to_row, t, dof, trees.work, out_row)
    return d


@wp.func
def store_counters(stats: wp.array2d(dtype=wp.int32), b: int, iterations: int, mixture: int, uniform: int):
    """End of a launch: the iteration count and this launch's mixture / uniform samples."""
    stats[b, STAT_ITERATIONS] = iterations
    stats[b, STAT_MIXTURE] = stats[b, STAT_MIXTURE] + mixture
    stats[b, STAT_UNIFORM] = stats[b, STAT_UNIFORM] + uniform


@wp.func
def edge_steps(d: float, resolution: float) -> int:
    return wp.max(int(wp.ceil(d / resolution)), 1)


@wp.func
def edge_free(robot: RobotArrays, env: EnvArrays, params: PlannerParams, trees: TreeArrays, e: int, from_row: int,
              to_in: wp.array2d(dtype=float), to_row: int, length: float, checks: wp.array(dtype=wp.int32),
              b: int) -> bool:
    """Instance b: is the edge from node `from_row` (in the tree: valid) to to_in[to_row], `length`
    long, free at the planner's resolution? Its checks are added to checks[b]."""
    return segment_free(robot, env, e, trees.nodes, from_row, to_in, to_row, edge_steps(length, params.resolution),
                        False, trees.work, 3 * b + 2, trees.link_pose, trees.sphere_world, b, checks, b)


@wp.func
def select_components(sampler: SamplerArrays, params: PlannerParams, trees: TreeArrays, e: int, b: int):
    """EXPERIENCE_CONNECT: instance b's components, its environment's centres nearest the goal (the root
    of tree 1), into trees.component[b] and trees.component_count[b]."""
    k0 = sampler.center_start[e]
    trees.component_count[b] = select_nearest_center(sampler, k0, sampler.center_start[e + 1] - k0, trees.nodes,
                                                     tree_row(params, b, 1, 0), params.experience_components,
                                                     trees.component, trees.component_key, b)


@wp.func
def draw_sample(sampler: SamplerArrays, robot: RobotArrays, params: PlannerParams, trees: TreeArrays, e: int, b: int,
                t: int, rng: wp.array(dtype=wp.uint32), r: int, row: int) -> bool:
    """Tree t's sample into trees.work[row] from stream r; True when it came from the mixture. With
    EXPERIENCE_CONNECT the start tree samples uniformly and the goal tree's components are instance b's
    selection (`select_components`)."""
    if params.experience == EXPERIENCE_CONNECT:
        return sample_listed(sampler, robot, e, wp.where(t == 0, 0.0, sampler.mix), trees.component,
                             trees.component_count[b], rng, r, trees.work, row, b)
    return sample_state(sampler, robot, e, sampler.mix, rng, r, trees.work, row)


@wp.func
def extend_to(robot: RobotArrays, env: EnvArrays, params: PlannerParams, trees: TreeArrays, e: int, b: int, t: int,
              row: int, target_row: int, cand_row: int, checks: wp.array(dtype=wp.int32)) -> int:
    """Grow tree t from node `row` towards work[target_row] in steps of at most the range until it is
    reached, an edge is blocked or the tree is full; returns the row of the last node added (or `row`)."""
    dof = robot.dof
    reached = bool(False)
    while not reached:
        d = steer(trees, row, target_row, cand_row, params.range, dof)
        if not edge_free(robot, env, params, trees, e, row, trees.work, cand_row, wp.min(d, params.range), checks, b):
            break
        grown = add_node(params, trees, b, t, cand_row, row, NO_DOMAIN, dof)
        if grown < 0:
            break
        row = grown
        reached = d <= params.range
    return row


@wp.kernel
def rrt_connect_kernel(
    # Model
    robot: RobotArrays,
    env: EnvArrays,
    sampler: SamplerArrays,
    params: PlannerParams,
    # In
    env_in: wp.array(dtype=wp.int32),
    iterations_in: wp.array(dtype=wp.int32),  # iterations of this launch (an array: launches are recorded)
    # In/Out (persist between launches; connection_out is only written)
    trees_inout: TreeArrays,
    rng_inout: wp.array(dtype=wp.uint32),
    status_inout: wp.array(dtype=wp.int32),
    connection_out: wp.array2d(dtype=wp.int32),
    stats_inout: wp.array2d(dtype=wp.int32),
    checks_inout: wp.array(dtype=wp.int32),
):
    b = wp.tid()
    if status_inout[b] != STATUS_RUNNING:
        return
    e = env_in[b]
    dof = robot.dof
    sample_row = 3 * b
    cand_row = 3 * b + 1
    it = stats_inout[b, STAT_ITERATIONS]  # counters kept locally, stored at the end of the launch
    mixture = int(0)
    uniform = int(0)
    if params.experience == EXPERIENCE_CONNECT and trees_inout.component_count[b] < 0:
        select_components(sampler, params, trees_inout, e, b)
    for _ in range(iterations_in[0]):
        ta = it % 2
        it += 1
        if params.balance != 0:
            ta = wp.where(trees_inout.count[b, 0] > trees_inout.count[b, 1], 1, 0)
        tb = 1 - ta
        # Sample, then grow tree ta one step towards the sample.
        from_mixture = draw_sample(sampler, robot, params, trees_inout, e, b, ta, rng_inout, b, sample_row)
        if from_mixture:
            mixture += 1
        else:
            uniform += 1
        near = nearest_node(params, trees_inout, b, ta, sample_row, dof)
        # Most samples fall outside the nearest node's domain: reject them before steering (by the
        # distance the search found: the same sum as dist_rows).
        if params.dynamic_domain != 0 and wp.sqrt(trees_inout.nearest_d2[b]) > trees_inout.node_value[near]:
            continue
        d = steer(trees_inout, near, sample_row, cand_row, params.range, dof)
        step = wp.min(d, params.range)
        # EXPERIENCE_CONNECT: a mixture sample beyond the range is connected to (grown on towards),
        # unless the first step was blocked (the retreat's shorter step would repeat the blocked one).
        onward = from_mixture and params.experience == EXPERIENCE_CONNECT and d > params.range
        if not edge_free(robot, env, params, trees_inout, e, near, trees_inout.work, cand_row, step, checks_inout,
                         b):
            onward = False
            if params.dynamic_domain != 0:
                trees_inout.node_value[near] = domain_after_block(params, trees_inout.node_value[near])
            if not retreat_applies(params, trees_inout.node_value[near], step):
                continue
            interpolate_rows(trees_inout.nodes, near, trees_inout.work, cand_row, params.retreat, dof,
                             trees_inout.work, cand_row)
            if not edge_free(robot, env, params, trees_inout, e, near, trees_inout.work, cand_row,
                             step * params.retreat, checks_inout, b):
                continue
        elif params.dynamic_domain != 0 and trees_inout.node_value[near] < NO_DOMAIN:
            trees_inout.node_value[near] = trees_inout.node_value[near] * (1.0 + params.dd_alpha)
        new_row = add_node(params, trees_inout, b, ta, cand_row, near, NO_DOMAIN, dof)
        if new_row < 0:
            status_inout[b] = STATUS_FULL
            break
        if onward:
            new_row = extend_to(robot, env, params, trees_inout, e, b, ta, new_row, sample_row, cand_row,
                                checks_inout)
        # Connect: grow tree tb towards the new node until it is reached or blocked.
        for j in range(dof):
            trees_inout.work[sample_row, j] = trees_inout.nodes[new_row, j]
        other = nearest_node(params, trees_inout, b, tb, sample_row, dof)
        while True:
            d = steer(trees_inout, other, sample_row, cand_row, params.range, dof)
            reached = d <= params.range
            if not edge_free(robot, env, params, trees_inout, e, other, trees_inout.work, cand_row,
                             wp.min(d, params.range), checks_inout, b):
                break
            if reached:
                status_inout[b] = STATUS_SOLVED
                connection_out[b, ta] = new_row
                connection_out[b, tb] = other
                break
            grown = add_node(params, trees_inout, b, tb, cand_row, other, NO_DOMAIN, dof)
            if grown < 0:
                status_inout[b] = STATUS_FULL
                break
            other = grown
        if status_inout[b] != STATUS_RUNNING:
            break
    store_counters(stats_inout, b, it, mixture, uniform)


@wp.func
def count_neighbors_and_update(params: PlannerParams, trees: TreeArrays, b: int, t: int, row: int,
                               target_row: int, dof: int) -> float:
    """BiEST density bookkeeping (OMPL's addMotion): nodes within the neighbour range of the new node
    (also in work[target_row]) gain one neighbour; returns the change of the tree's weight sum."""
    base = tree_row(params, b, t, 0)
    r2 = params.neighbor_range * params.neighbor_range
    if params.simd_scan != 0:
        return simd_count_neighbors(trees.node_columns, (2 * b + t) * dof, trees.count[b, t], trees.work, target_row,
                                    r2, row - base, trees.node_value, base, dof)
    n = int(0)
    delta = float(0.0)
    trees.kd_stack[b, 0] = base
    trees.kd_bound[b, 0] = 0.0
    sp = int(1)
    depth_limit = trees.kd_stack.shape[1] - 2
    while sp > 0:
        sp -= 1
        node = trees.kd_stack[b, sp]
        if trees.kd_bound[b, sp] > r2:
            continue
        if node != row and dist2_row_work(trees, node, target_row, dof) <= r2:
            n += 1
            old = trees.node_value[node]
            trees.node_value[node] = old + 1.0
            delta += 1.0 / (old + 2.0) - 1.0 / (old + 1.0)
        k = trees.kd_dim[node]
        diff = trees.work[target_row, k] - trees.nodes[node, k]
        for side in range(2):
            child = trees.kd_left[node]
            plane = float(0.0)
            if side == 1:
                child = trees.kd_right[node]
            if (side == 0 and diff >= 0.0) or (side == 1 and diff < 0.0):
                plane = diff * diff
            if child >= 0 and plane <= r2:
                if sp < depth_limit:
                    trees.kd_stack[b, sp] = child
                    trees.kd_bound[b, sp] = plane
                    sp += 1
    trees.node_value[row] = float(n)
    return delta + 1.0 / (float(n) + 1.0)


@wp.kernel
def biest_kernel(
    # Model
    robot: RobotArrays,
    env: EnvArrays,
    sampler: SamplerArrays,
    params: PlannerParams,
    # In
    env_in: wp.array(dtype=wp.int32),
    iterations_in: wp.array(dtype=wp.int32),  # iterations of this launch (an array: launches are recorded)
    # In/Out (persist between launches; connection_out is only written)
    trees_inout: TreeArrays,
    rng_inout: wp.array(dtype=wp.uint32),
    status_inout: wp.array(dtype=wp.int32),
    connection_out: wp.array2d(dtype=wp.int32),
    stats_inout: wp.array2d(dtype=wp.int32),
    checks_inout: wp.array(dtype=wp.int32),
):
    """Bidirectional EST as OMPL's BiEST: density-weighted node choice, expansion within range."""
    b = wp.tid()
    if status_inout[b] != STATUS_RUNNING:
        return
    e = env_in[b]
    dof = robot.dof
    sample_row = 3 * b
    cand_row = 3 * b + 1
    it = stats_inout[b, STAT_ITERATIONS]  # counters kept locally, stored at the end of the launch
    mixture = int(0)
    uniform = int(0)
    for _ in range(iterations_in[0]):
        ta = it % 2
        it += 1
        tb = 1 - ta
        # Choose a node with probability proportional to 1 / (1 + neighbours).
        u = uniform01(rng_inout, b) * trees_inout.weight_sum[b, ta]
        base = tree_row(params, b, ta, 0)
        n = trees_inout.count[b, ta]
        chosen = base + n - 1
        if params.simd_scan != 0:
            chosen = base + simd_weighted_choice(trees_inout.node_value, base, n, u)
        else:
            acc = float(0.0)
            for i in range(n):
                acc += 1.0 / (trees_inout.node_value[base + i] + 1.0)
                if acc >= u:
                    chosen = base + i
                    break
        for j in range(dof):
            trees_inout.work[sample_row, j] = trees_inout.nodes[chosen, j]
        if sample_near(sampler, robot, e, params.range, rng_inout, b, trees_inout.work, sample_row, cand_row):
            mixture += 1
        else:
            uniform += 1
        d = dist_rows(trees_inout.nodes, chosen, trees_inout.work, cand_row, dof)
        if not edge_free(robot, env, params, trees_inout, e, chosen, trees_inout.work, cand_row, d, checks_inout,
                         b):
            continue
        new_row = add_node(params, trees_inout, b, ta, cand_row, chosen, 0.0, dof)
        if new_row < 0:
            status_inout[b] = STATUS_FULL
            break
        # Density bookkeeping and connection attempts both measure from the new node.
        for j in range(dof):
            trees_inout.work[sample_row, j] = trees_inout.nodes[new_row, j]
        trees_inout.weight_sum[b, ta] = trees_inout.weight_sum[b, ta] + count_neighbors_and_update(
            params, trees_inout, b, ta, new_row, sample_row, dof)
        # Try to connect to the other tree's nodes within the neighbour range, nearest first.
        tried = int(0)
        last = float(-1.0)
        while status_inout[b] == STATUS_RUNNING and tried < trees_inout.count[b, tb]:
            best_row = nearest_beyond(params, trees_inout, b, tb, sample_row, last, dof)
            if best_row < 0:
                break
            best = wp.sqrt(trees_inout.nearest_d2[b])  # work[sample_row] holds the new node
            if best > params.neighbor_range:
                break
            tried += 1
            last = best * best
            if edge_free(robot, env, params, trees_inout, e, new_row, trees_inout.nodes, best_row, best, checks_inout,
                         b):
                status_inout[b] = STATUS_SOLVED
                connection_out[b, ta] = new_row
                connection_out[b, tb] = best_row
        if status_inout[b] != STATUS_RUNNING:
            break
    store_counters(stats_inout, b, it, mixture, uniform)


@wp.kernel
def reset_trees_kernel(
    # Model
    robot: RobotArrays,
    env: EnvArrays,
    params: PlannerParams,
    probe_direction: wp.array(dtype=wp.vec3),  # the goal probe's rays (unit vectors; params.probe)
    # In
    env_in: wp.array(dtype=wp.int32),
    start_in: wp.array2d(dtype=float),
    goal_in: wp.array2d(dtype=float),
    seed_in: wp.array(dtype=wp.int32),
    root_value: float,
    lanes: int,  # threads per instance: each keeps its own copy of the instance's random stream
    # Out
    trees_out: TreeArrays,  # the roots, sizes and weights (the other rows are left as they are)
    rng_out: wp.array(dtype=wp.uint32),
    status_out: wp.array(dtype=wp.int32),
    stats_out: wp.array2d(dtype=wp.int32),
    checks_out: wp.array(dtype=wp.int32),
    blocked_out: wp.array(dtype=wp.int32),  # with params.probe: the goal probe's blocked rays
):
    """Instance b: tree 0 = {start_in[b]}, tree 1 = {goal_in[b]}, fresh random state and counters.

    Both roots are checked here (one SIMD block on the CPU) rather than in a launch of their own:
    status STATUS_INVALID_ENDPOINTS if either is invalid (the host then finds out which and why).
    With params.probe, the goal probe's count too (here, not in a launch of its own: its Python and
    launch cost more than its rays on the tables' ~1 ms plans).
    """
    b = wp.tid()
    for t in range(2):
        row = tree_row(params, b, t, 0)
        dof = start_in.shape[1]
        for j in range(dof):
            if t == 0:
                trees_out.nodes[row, j] = start_in[b, j]
            else:
                trees_out.nodes[row, j] = goal_in[b, j]
            if params.simd_scan != 0:
                trees_out.node_columns[(2 * b + t) * dof + j, 0] = trees_out.nodes[row, j]
        trees_out.parent[row] = -1
        if params.kd_tree != 0:
            trees_out.kd_left[row] = -1
            trees_out.kd_right[row] = -1
            trees_out.kd_dim[row] = 0
        trees_out.node_value[row] = root_value
        trees_out.count[b, t] = 1
        trees_out.weight_sum[b, t] = 1.0
    trees_out.component_count[b] = -1  # EXPERIENCE_CONNECT: selected for this goal at the next launch
    for lane in range(lanes):
        rng_out[b * lanes + lane] = wp.rand_init(seed_in[b])
    # The edge start -> goal at one step tests exactly its two ends (interpolation returns b at t = 1).
    scratch = 3 * b * lanes  # lane 0's work rows and scratch slot, in either kernel's layout
    valid = segment_free(robot, env, env_in[b], start_in, b, goal_in, b, 1, True, trees_out.work, scratch + 2,
                         trees_out.link_pose, trees_out.sphere_world, b * lanes, checks_out, b)
    status_out[b] = wp.where(valid, STATUS_RUNNING, STATUS_INVALID_ENDPOINTS)
    if params.probe != 0:
        fk_links(robot, goal_in, b, b * lanes, trees_out.link_pose)
        origin = wp.transform_get_translation(trees_out.link_pose[b * lanes, params.probe_link])
        blocked_out[b] = blocked_count(env, env_in[b], origin, params.probe_reach, probe_direction)
    for k in range(stats_out.shape[1]):
        stats_out[b, k] = 0
    checks_out[b] = 0  # the roots' checks are not the search's
