"""Configuration samplers as data: uniform, or a Gaussian mixture mixed with uniform (FIRE, STATIC).

With probability lambda (FIRE's; `SamplerArrays.mix`, or a tree's own, see `sample_state`) a centre
of the instance's environment is drawn by a uniform index (the components are equally weighted: O(1)
per sample, whatever their number) and N(0, sigma^2 I) noise is added; otherwise the sample is
uniform within the joint limits. Samples are clamped to the limits. An environment without centres
samples uniformly.
"""

import warp as wp

from .fk import dist2_rows
from .simd_scan import column_scan
from .types import RobotArrays, SamplerArrays

wp.set_module_options({"enable_backward": False})


@wp.func
def uniform01(rng: wp.array(dtype=wp.uint32), b: int) -> float:
    s = rng[b]
    x = wp.randf(s)
    rng[b] = s
    return x


@wp.func
def clamp_to_limits(robot: RobotArrays, j: int, x: float) -> float:
    return wp.clamp(x, robot.lower[j], robot.upper[j])


@wp.func_native("""
wp::uint32 state = wp::index(rng, b);
const int dof = robot.dof;
// sampler.wide of the samples at twice sigma (no draw without: the paper's GMM keeps its stream)
const float sigma = sampler.wide > 0.0f && wp::randf(state) < sampler.wide ? 2.0f * sampler.sigma : sampler.sigma;
for (int j = 0; j < dof; j += 2) {
    // Marsaglia's polar method: two independent N(0, 1) numbers per point drawn in the unit disc
    // (one log and one square root per pair; wp::randn spends a log, a root and a cosine on each).
    float u, v, s;
    do {
        u = 2.0f * wp::randf(state) - 1.0f;
        v = 2.0f * wp::randf(state) - 1.0f;
        s = u * u + v * v;
    } while (s >= 1.0f || s == 0.0f);
    const float f = wp::sqrt(-2.0f * wp::log(s) / s);
    const float z[2] = {u * f, v * f};
    for (int i = 0; i < 2 && j + i < dof; ++i) {
        const float x = wp::index(sampler.centers, k, j + i) + sigma * z[i];
        wp::index(out, row, j + i) = wp::clamp(x, robot.lower.data[j + i], robot.upper.data[j + i]);
    }
}
wp::index(rng, b) = state;
""")
def perturb_center(sampler: SamplerArrays, robot: RobotArrays, k: int, rng: wp.array(dtype=wp.uint32), b: int,
                   out: wp.array2d(dtype=float), row: int):
    """out[row] = centre k + N(0, sigma^2 I) (a share `sampler.wide` of them N(0, 4 sigma^2 I)), clamped to the limits."""
    ...


@wp.func_native("""
wp::uint32 state = wp::index(rng, b);
for (int j = 0; j < robot.dof; ++j) {
    const float lower = robot.lower.data[j];
    wp::index(out, row, j) = lower + wp::randf(state) * (robot.upper.data[j] - lower);
}
wp::index(rng, b) = state;
""")
def uniform_fill(robot: RobotArrays, rng: wp.array(dtype=wp.uint32), b: int, out: wp.array2d(dtype=float), row: int):
    """out[row] = a uniform configuration (the stream's next dof numbers)."""
    ...


@wp.func
def sample_state(
    # Model
    sampler: SamplerArrays,
    robot: RobotArrays,
    # In
    e: int,
    mix: float,  # lambda for this sample (`sampler.mix`, or a tree's own)
    # In/Out
    rng_inout: wp.array(dtype=wp.uint32),  # stream b advances
    b: int,
    # Out
    out: wp.array2d(dtype=float),
    row: int,
) -> bool:
    """Draw one configuration into out[row]; True when it came from the mixture."""
    k0 = sampler.center_start[e]
    k1 = sampler.center_start[e + 1]
    if k1 > k0 and uniform01(rng_inout, b) < mix:
        k = wp.min(k0 + int(uniform01(rng_inout, b) * float(k1 - k0)), k1 - 1)
        perturb_center(sampler, robot, k, rng_inout, b, out, row)
        return True
    uniform_fill(robot, rng_inout, b, out, row)
    return False


@wp.func
def sample_listed(
    # Model
    sampler: SamplerArrays,
    robot: RobotArrays,
    # In
    e: int,
    mix: float,
    order: wp.array2d(dtype=wp.int32),  # row `b`: component offsets, the first `count` drawn from
    count: int,
    # In/Out
    rng_inout: wp.array(dtype=wp.uint32),  # stream r advances
    r: int,
    # Out
    out: wp.array2d(dtype=float),
    row: int,
    b: int,
) -> bool:
    """`sample_state` with the component drawn (uniformly, O(1)) among the environment's centres
    order[b, 0 .. count); True when the sample came from the mixture."""
    if count > 0 and uniform01(rng_inout, r) < mix:
        i = wp.min(int(uniform01(rng_inout, r) * float(count)), count - 1)
        perturb_center(sampler, robot, sampler.center_start[e] + order[b, i], rng_inout, r, out, row)
        return True
    uniform_fill(robot, rng_inout, r, out, row)
    return False


# The m nearest so far as a max-heap in order[b, :m], their squared distances in keys[b, :m]: a centre
# that is not nearer than the heap's top costs one comparison, and only ~m log(n / m) of n displace it.
_HEAP = r"""const int m = count < n ? count : n;
if (m <= 0) return 0;
int* heap = &wp::index(order, b, 0);  // (rows of freshly allocated arrays: unit inner stride)
float* heap_key = &wp::index(keys, b, 0);
auto sift_down = [&](int pos, int item, float item_key) {
    while (true) {
        int child = 2 * pos + 1;
        if (child >= m) break;
        if (child + 1 < m && heap_key[child + 1] > heap_key[child]) ++child;
        if (heap_key[child] <= item_key) break;
        heap[pos] = heap[child];
        heap_key[pos] = heap_key[child];
        pos = child;
    }
    heap[pos] = item;
    heap_key[pos] = item_key;
};
for (int i = 0; i < m; ++i) {
    heap[i] = i;
    heap_key[i] = key(i);
}
for (int pos = m / 2 - 1; pos >= 0; --pos) sift_down(pos, heap[pos], heap_key[pos]);
"""


@wp.func_native(r"""const int dof = target.shape[1];
const int rs = (int)(centers.strides[0] / sizeof(float)), cs = (int)(centers.strides[1] / sizeof(float));
const int qs = (int)(target.strides[1] / sizeof(float));
const float* c0 = &wp::index(centers, k0, 0);
const float* q = &wp::index(target, target_row, 0);
auto key = [&](int i) {
    const float* c = c0 + i * rs;
    float s = 0.0f;
    for (int j = 0; j < dof; ++j) {
        const float d = c[j * cs] - q[j * qs];
        s += d * d;
    }
    return s;
};
""" + _HEAP + r"""for (int i = m; i < n; ++i) {
    const float d = key(i);
    if (d < heap_key[0]) sift_down(0, i, d);
}
return m;
""")
def select_nearest(centers: wp.array2d(dtype=float), k0: int, n: int, target: wp.array2d(dtype=float),
                   target_row: int, count: int, order: wp.array2d(dtype=wp.int32), keys: wp.array2d(dtype=float),
                   b: int) -> int:
    """order[b, :m] = the offsets (into centres [k0, k0 + n)) of the m = min(count, n) centres nearest
    to target[target_row], in no particular order (keys[b, :m]: scratch); returns m. O(n log m) at worst."""
    ...


@wp.func_native(column_scan("0", r"""auto key = [&](int i) {  // centre k0 + i, across the columns
    float s = 0.0f;
    for (int j = 0; j < dof; ++j) {
        const float d = col0[j * stride + k0 + i] - q[j];
        s += d * d;
    }
    return s;
};
""" + _HEAP + r"""const int k1 = k0 + n, first = k0 + m;
for (int i = first - first % 8; i < k1; i += 8) {
{distance}    const vi hit = (d < heap_key[0]) & (idx >= first) & (idx < k1);
    if (!__builtin_reduce_or(hit)) continue;
    for (int w = 0; w < 8; ++w)
        if (hit[w] && d[w] < heap_key[0]) sift_down(0, i + w - k0, d[w]);  // (the top shrinks)
}
return m;
"""))
def simd_select_nearest(columns: wp.array2d(dtype=float), column_row: int, k0: int, n: int,
                        work: wp.array2d(dtype=float), target_row: int, count: int, dof: int,
                        order: wp.array2d(dtype=wp.int32), keys: wp.array2d(dtype=float), b: int) -> int:
    """`select_nearest` by 8-centre blocks of the column layout (reads up to 7 columns past k0 + n)."""
    ...


@wp.func
def select_nearest_center(sampler: SamplerArrays, k0: int, n: int, target: wp.array2d(dtype=float),
                          target_row: int, count: int, order: wp.array2d(dtype=wp.int32),
                          keys: wp.array2d(dtype=float), b: int) -> int:
    """`select_nearest` over the sampler's centres [k0, k0 + n), by the column layout where it has one."""
    if sampler.simd != 0:
        return simd_select_nearest(sampler.center_columns, 0, k0, n, target, target_row, count, target.shape[1],
                                   order, keys, b)
    return select_nearest(sampler.centers, k0, n, target, target_row, count, order, keys, b)


@wp.func_native(column_scan("-1", r"""int count = 0;
for (int pass = 0; pass < 2; ++pass) {
    int target = pass == 0 ? 0 : (int)(u * (float)count);
    if (pass == 1) {
        if (count == 0) return -1;
        if (target > count - 1) target = count - 1;
    }
    for (int i = k0; i < k1; i += 8) {
{distance}        vi hit = (d <= r2) & (idx < k1);
        int hits = -__builtin_reduce_add(hit);
        if (pass == 0) { count += hits; continue; }
        if (target < hits) {
            for (int w = 0; w < 8; ++w) {
                if (!hit[w]) continue;
                if (target == 0) return i + w;
                --target;
            }
        }
        target -= hits;
    }
}
return -1;
"""))
def simd_near_center(columns: wp.array2d(dtype=float), column_row: int, k0: int, k1: int,
                     work: wp.array2d(dtype=float), target_row: int, r2: float, u: float, dof: int) -> int:
    """`near_center` by 8-centre blocks of the column layout (reads up to 7 columns past k1)."""
    ...


@wp.func
def near_center(sampler: SamplerArrays, k0: int, k1: int, work: wp.array2d(dtype=float), near_row: int,
                r2: float, u: float, dof: int) -> int:
    """The floor(u * n)-th (in index order) of the n centres in [k0, k1) within squared distance r2
    of work[near_row], -1 if n = 0: a uniform choice among them from one random number."""
    if sampler.simd != 0:
        return simd_near_center(sampler.center_columns, 0, k0, k1, work, near_row, r2, u, dof)
    count = int(0)
    for k in range(k0, k1):
        if dist2_rows(sampler.centers, k, work, near_row, dof) <= r2:
            count += 1
    if count == 0:
        return -1
    target = wp.min(int(u * float(count)), count - 1)
    for k in range(k0, k1):
        if dist2_rows(sampler.centers, k, work, near_row, dof) <= r2:
            if target == 0:
                return k
            target -= 1
    return -1


@wp.func
def sample_near(
    # Model
    sampler: SamplerArrays,
    robot: RobotArrays,
    # In
    e: int,
    radius: float,
    # In/Out
    rng_inout: wp.array(dtype=wp.uint32),  # stream b advances
    b: int,
    work_inout: wp.array2d(dtype=float),  # row near_row is read, row out_row written
    near_row: int,
    out_row: int,
) -> bool:
    """Local sample around work_inout[near_row] (BiEST's expansion) into work_inout[out_row].

    With probability `mix`, a mixture centre within `radius` of the node is perturbed (seed paper
    Sec. IV-E); without such a centre, or otherwise, uniform in the box of half-width `radius`
    around the node (OMPL's sampleUniformNear), clamped to the limits.
    """
    k0 = sampler.center_start[e]
    k1 = sampler.center_start[e + 1]
    if k1 > k0 and uniform01(rng_inout, b) < sampler.mix:
        chosen = near_center(sampler, k0, k1, work_inout, near_row, radius * radius, uniform01(rng_inout, b),
                             robot.dof)
        if chosen >= 0:
            perturb_center(sampler, robot, chosen, rng_inout, b, work_inout, out_row)
            return True
    for j in range(robot.dof):
        x = work_inout[near_row, j] + radius * (2.0 * uniform01(rng_inout, b) - 1.0)
        work_inout[out_row, j] = clamp_to_limits(robot, j, x)
    return False
