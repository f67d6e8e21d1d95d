"""FIRE's query embedding and latent radius union on the CPU (seed paper Sec. IV-D, IV-E).

Latent points are rows of `width` floats: the latent padded with zeros to 8, 16 or 32 (one SIMD
vector per 8 dimensions; each kernel instantiates its body for the row width, so loops over it unroll).

- `code_part_kernel`: the encoder's occupancy branch (convolution, ReLU, MaxPool) and the first
  layer's weights on it, per occupancy code; `code_rows_kernel`: a workspace's codes looked up in the
  encoder's kept table (a hash table), the new ones computed into it.
- `embed_kernel`: the encoder's layers after the occupancy branch for the queries of one or two targets
  over one workspace's local grids (all, or those near the target's projection points), 8 grids per
  SIMD step: x_proj from the grid centres and the targets' projection points, the first layer (the
  occupancy codes' part gathered from the encoder's table), ReLU, the remaining layers, then the
  retriever's orthonormal basis.
- `build_tree_kernel`: a K-D tree over the database's rows (split at the midpoint of the widest side,
  tight boxes, nodes breadth-first so a parent precedes its children, leaves of at most 32).
- `union_kernel`: the same tree over the query rows (its leaves, of at most `query_group` queries, are
  groups with a representative, the query nearest the box centre, and a radius), then a dual-tree
  traversal, depth first with the nearest pairs first: a (query node, database node) pair is dropped
  when the boxes are r apart and an inner database node taken whole when its box lies within r of the
  whole query box; two inner nodes give their four child pairs, an inner node and a leaf the inner
  node's two. Between a database leaf and a query node of at most `query_leaf` queries, each database
  point (8 per SIMD step, the database's columns) meets each group's representative (a hit within r,
  the group out of reach beyond r + its radius) and, between the two, its members. Boxes and reaches
  decide only with a relative margin of 1e-5 (float rounding); every hit is an exact squared distance
  below r^2, so the rows are an exhaustive search's. Last, the entries whose primitive was hit and
  their distinct sample rows, in order.

CUDA modules compile the snippets to no-ops: the database and the queries live on the host.
"""

import warp as wp

from . import primitives
from .collide import CUDA_GUARD
from .types import EncoderArrays

wp.set_module_options({"enable_backward": False, "optimization_level": 3})

MAX_WIDTH = 32  # floats per latent row
MAX_LEAF = 32  # points per database leaf: its hits are one 32-bit mask
MAX_UNITS = 128  # units per encoder layer the embedding's local arrays hold
MAX_PROJECTIONS = 32
MAX_CHANNELS = 16  # convolution channels of the occupancy branch
TREE_INFO = 4  # node_info columns: start, end, first child (-1: a leaf; the second is first + 1), parent

_HEAD = r"""
typedef float vf __attribute__((ext_vector_type(8)));
typedef int vi __attribute__((ext_vector_type(8)));
auto hsum = [](vf v) -> float { return ((v[0] + v[1]) + (v[2] + v[3])) + ((v[4] + v[5]) + (v[6] + v[7])); };
auto load = [](const float* p) -> vf { vf v; __builtin_memcpy(&v, p, sizeof(vf)); return v; };
auto store = [](float* p, vf v) { __builtin_memcpy(p, &v, sizeof(vf)); };
struct NV1 { enum { value = 1 }; };
struct NV2 { enum { value = 2 }; };
struct NV4 { enum { value = 4 }; };
"""

# `run(tag)`, a generic lambda whose `decltype(tag)::value` is the row width in vectors, instantiated
# for the rows at hand.
_DISPATCH = """
switch ({width}) {{
case 8: {ret}run(NV1{{}}); break;
case 16: {ret}run(NV2{{}}); break;
default: {ret}run(NV4{{}}); break;
}}
"""

_WIDTH = "constexpr int nv = decltype(tag)::value, width = 8 * nv;\n"

# The K-D tree builder: build(rows, index, tmp_rows, tmp_index, n, leaf, info, lo_out, hi_out,
# capacity) -> node count. It reorders the rows (and index, unless null) into leaf order.
_BUILD = r"""
auto build = [&](float* rows, int* index, float* tmp_rows, int* tmp_index, int n, int leaf, int* info,
                 float* lo_out, float* hi_out, int capacity) -> int {
    if (n == 0) return 0;
    int count = 1;
    info[0] = 0; info[1] = n; info[2] = -1; info[3] = -1;
    // The nodes of one depth are consecutive; their rows lie in rows (even depths) or tmp_rows (odd),
    // a split writing the other, and a leaf's rows go back to rows.
    float* buffer[2] = {rows, tmp_rows};
    int* order[2] = {index, tmp_index};
    int depth_end = 1, side = 0;
    for (int node = 0; node < count; ++node) {
        if (node == depth_end) { depth_end = count; side ^= 1; }
        const float* src = buffer[side];
        const int start = info[4 * node], end = info[4 * node + 1];
        vf lo[nv], hi[nv];
        for (int c = 0; c < nv; ++c) hi[c] = lo[c] = load(src + (size_t)start * width + 8 * c);
        for (int i = start + 1; i < end; ++i)
            for (int c = 0; c < nv; ++c) {
                const vf x = load(src + (size_t)i * width + 8 * c);
                lo[c] = x < lo[c] ? x : lo[c];
                hi[c] = x > hi[c] ? x : hi[c];
            }
        int split = 0;
        float widest = -1.0f;
        for (int c = 0; c < nv; ++c) {
            store(lo_out + (size_t)node * width + 8 * c, lo[c]);
            store(hi_out + (size_t)node * width + 8 * c, hi[c]);
            const vf extent = hi[c] - lo[c];
            for (int k = 0; k < 8; ++k) if (extent[k] > widest) { widest = extent[k]; split = 8 * c + k; }
        }
        if (end - start <= leaf || !(widest > 0.0f) || count + 2 > capacity) {
            if (side)
                for (int i = start; i < end; ++i) {
                    for (int c = 0; c < nv; ++c)
                        store(rows + (size_t)i * width + 8 * c, load(src + (size_t)i * width + 8 * c));
                    if (index) index[i] = tmp_index[i];
                }
            continue;
        }
        // A branchless partition at the midpoint; one that rounding left one-sided halves by count
        // (the boxes are the points' own, so any split is valid).
        float* dst_rows = buffer[side ^ 1];
        const int* src_index = order[side];
        int* dst_index = order[side ^ 1];
        const float mid = 0.5f * (lo[split / 8][split % 8] + hi[split / 8][split % 8]);
        int nl = 0, nr = 0;
        for (int i = start; i < end; ++i) {
            const bool left = src[(size_t)i * width + split] < mid;
            const int dst = left ? start + nl : end - 1 - nr;
            nl += left;
            nr += !left;
            for (int c = 0; c < nv; ++c)
                store(dst_rows + (size_t)dst * width + 8 * c, load(src + (size_t)i * width + 8 * c));
            if (index) dst_index[dst] = src_index[i];
        }
        int cut = start + nl;
        if (cut == start || cut == end) cut = (start + end) / 2;
        info[4 * node + 2] = count;
        for (int c = 0; c < 2; ++c) {
            int* child = info + 4 * (count + c);
            child[0] = c == 0 ? start : cut;
            child[1] = c == 0 ? cut : end;
            child[2] = -1;
            child[3] = node;
        }
        count += 2;
    }
    return count;
};
"""


@wp.func_native(CUDA_GUARD.format(cuda="return 0;", cpu=_HEAD + r"""
for (int i = 0; i < rows_inout.shape[0]; ++i) wp::index(index_out, i) = i;
auto run = [&](auto tag) -> int {
""" + _WIDTH + _BUILD + r"""
    return build(&wp::index(rows_inout, 0, 0), &wp::index(index_out, 0), &wp::index(tmp_rows, 0, 0),
                 &wp::index(tmp_index, 0), rows_inout.shape[0], leaf_size, &wp::index(node_info_out, 0, 0),
                 &wp::index(node_lo_out, 0, 0), &wp::index(node_hi_out, 0, 0), node_info_out.shape[0]);
};
""" + _DISPATCH.format(width="rows_inout.shape[1]", ret="return ") + "return 0;\n"))
def build_tree(rows_inout: wp.array2d(dtype=float), leaf_size: int, index_out: wp.array(dtype=wp.int32),
               tmp_rows: wp.array2d(dtype=float), tmp_index: wp.array(dtype=wp.int32),
               node_info_out: wp.array2d(dtype=wp.int32), node_lo_out: wp.array2d(dtype=float),
               node_hi_out: wp.array2d(dtype=float)) -> int:
    """K-D tree over the rows, reordered into leaf order (index_out[i]: the input row now at i) -> its
    node count (at most node_info_out's rows)."""
    ...


@wp.kernel
def build_tree_kernel(
    # In
    leaf_size: int,
    # Scratch
    tmp_rows: wp.array2d(dtype=float),
    tmp_index: wp.array(dtype=wp.int32),
    # Out
    rows_inout: wp.array2d(dtype=float),
    index_out: wp.array(dtype=wp.int32),
    node_info_out: wp.array2d(dtype=wp.int32),
    node_lo_out: wp.array2d(dtype=float),
    node_hi_out: wp.array2d(dtype=float),
    count_out: wp.array(dtype=wp.int32),
):
    """One thread: `build_tree`; count_out[0] = its node count."""
    count_out[0] = build_tree(rows_inout, leaf_size, index_out, tmp_rows, tmp_index, node_info_out, node_lo_out,
                              node_hi_out)


@wp.func_native(CUDA_GUARD.format(cuda="", cpu=_HEAD + f"const int MAX_CHANNELS = {MAX_CHANNELS};\n" + r"""
// conv_w[16 n + v]: the convolution's outputs (columns: pooling-window position, channel, pooled cell)
// when nibble n of the code (bits 4n .. 4n + 3) is v and the others 0; a code's outputs are the sum
// of its 16 nibbles' rows (a quarter of the adds of summing one row per set bit).
const int conv_vectors = conv_w.shape[1] / 8, pooled_vectors = conv_vectors / 8, unit_vectors = code_w.shape[1] / 8;
const unsigned long long code = (unsigned long long)wp::index(code_in, i);
vf acc[MAX_CHANNELS * 8];
for (int v = 0; v < conv_vectors; ++v) acc[v] = load(&wp::index(conv_b, 8 * v));
for (int n = 0; n < 16; ++n) {
    const int nibble = (int)((code >> (4 * n)) & 15ull);
    if (!nibble) continue;
    const float* row = &wp::index(conv_w, 16 * n + nibble, 0);
    for (int v = 0; v < conv_vectors; ++v) acc[v] += load(row + 8 * v);
}
vf pooled[MAX_CHANNELS];
for (int v = 0; v < pooled_vectors; ++v) {
    vf m = acc[v] > 0.0f ? acc[v] : 0.0f;
    for (int w = 1; w < 8; ++w) { const vf x = acc[w * pooled_vectors + v]; m = x > m ? x : m; }
    pooled[v] = m;
}
float* out = &wp::index(part_out, out_row, 0);
for (int u = 0; u < unit_vectors; ++u) {
    vf a = 0.0f;
    for (int v = 0; v < pooled_vectors; ++v)
        for (int k = 0; k < 8; ++k) a += pooled[v][k] * load(&wp::index(code_w, 8 * v + k, 8 * u));
    store(out + 8 * u, a);
}
"""))
def code_part(conv_w: wp.array2d(dtype=float), conv_b: wp.array(dtype=float), code_w: wp.array2d(dtype=float),
              code_in: wp.array(dtype=wp.uint64), i: int, part_out: wp.array2d(dtype=float), out_row: int):
    """part_out[out_row] = the first layer's occupancy part of code_in[i] (ReLU and MaxPool of the convolution)."""
    ...


@wp.func_native(CUDA_GUARD.format(cuda="return 0;", cpu=r"""
// Open addressing, linear probing; key 0 marks an empty slot (codes of non-empty grids are non-zero).
const unsigned long long code = (unsigned long long)wp::index(code_in, i);
const unsigned long long mask = (unsigned long long)(keys.shape[0] - 1);  // a power of two
unsigned long long h = code * 0x9E3779B97F4A7C15ull;
unsigned long long slot = (h ^ (h >> 29)) & mask;
while (true) {
    const unsigned long long k = (unsigned long long)wp::index(keys, (int)slot);
    if (k == code || k == 0ull) return (int)slot;
    slot = (slot + 1ull) & mask;
}
"""))
def code_slot(keys: wp.array(dtype=wp.uint64), code_in: wp.array(dtype=wp.uint64), i: int) -> int:
    """The slot of code_in[i] in the hash table `keys`, or the empty slot where it goes (the table is
    never full: the host keeps it at most half filled)."""
    ...


@wp.kernel
def code_part_kernel(
    # Model
    conv_w: wp.array2d(dtype=float),
    conv_b: wp.array(dtype=float),
    code_w: wp.array2d(dtype=float),
    # In
    code_in: wp.array(dtype=wp.uint64),
    # Out
    part_out: wp.array2d(dtype=float),
):
    """One code per thread: the encoder's occupancy branch and the first layer's weights on it.

    conv_w (256, 8 * pooled): the 3x3x3 convolution as a map from the 16 nibbles of the code (row
    16 n + v: nibble n = v; columns ordered pooling-window position, channel, pooled cell; pooled =
    channels * 8, channels <= MAX_CHANNELS);
    code_w (pooled, units padded to a multiple of 8).
    """
    i = wp.tid()
    code_part(conv_w, conv_b, code_w, code_in, i, part_out, i)


@wp.func
def assign_code_rows(conv_w: wp.array2d(dtype=float), conv_b: wp.array(dtype=float), code_w: wp.array2d(dtype=float),
                     code_in: wp.array(dtype=wp.uint64), count: int, limit: int, key_inout: wp.array(dtype=wp.uint64),
                     key_row_inout: wp.array(dtype=wp.int32), filled_inout: wp.array(dtype=wp.int32),
                     table_inout: wp.array2d(dtype=float), row_out: wp.array(dtype=wp.int32)) -> int:
    """row_out[i] = the table row of code_in[i] for i < count; a code not yet kept takes the next free row
    and its occupancy part is computed there (`code_part`), unless `limit` rows are in use: then
    filled_inout[1] = 1, the rest is left undone and 0 returned (else 1). The host keeps the hash table
    at most half full and table_inout as long as the rows the call can fill."""
    filled = filled_inout[0]
    done = int(1)
    for i in range(count):
        if done == 1:
            slot = code_slot(key_inout, code_in, i)
            if key_inout[slot] == code_in[i]:
                row_out[i] = key_row_inout[slot]
            elif filled >= limit:
                filled_inout[1] = 1
                done = 0
            else:
                key_inout[slot] = code_in[i]
                key_row_inout[slot] = filled
                code_part(conv_w, conv_b, code_w, code_in, i, table_inout, filled)
                row_out[i] = filled
                filled += 1
    filled_inout[0] = filled
    return done


@wp.kernel
def code_rows_kernel(
    # Model
    conv_w: wp.array2d(dtype=float),
    conv_b: wp.array(dtype=float),
    code_w: wp.array2d(dtype=float),
    # In
    code_in: wp.array(dtype=wp.uint64),
    count_in: wp.array(dtype=wp.int32),  # [codes, rows the table may fill] (an array: the launch is recorded)
    # In/Out (the encoder's kept codes: a hash table of codes and their rows of table_inout)
    key_inout: wp.array(dtype=wp.uint64),
    key_row_inout: wp.array(dtype=wp.int32),
    filled_inout: wp.array(dtype=wp.int32),  # [rows in use, 1 if a new code found the table at its limit]
    table_inout: wp.array2d(dtype=float),
    # Out
    row_out: wp.array(dtype=wp.int32),
):
    """One thread: `assign_code_rows` of code_in[:count_in[0]] within count_in[1] rows."""
    assign_code_rows(conv_w, conv_b, code_w, code_in, count_in[0], count_in[1], key_inout, key_row_inout,
                     filled_inout, table_inout, row_out)


_EMBED_LIMITS = f"const int MAX_UNITS = {MAX_UNITS}, MAX_PROJ = {MAX_PROJECTIONS};\n"


@wp.func_native(CUDA_GUARD.format(cuda="", cpu=_HEAD + _EMBED_LIMITS + r"""
const int units = first_b.shape[0], projections = first_w.shape[0] - 3, dof = target_w.shape[0];
const int table_stride = (int)(code_table.strides[0] / sizeof(float));
const float* table = &wp::index(code_table, 0, 0);
const int layers = layer_dims.shape[0], latent = basis.shape[0];
const float* w_all = &wp::index(layer_w, 0);
// out[u] += sum_i in[i] * w[i * n_out + u] (8 rows per vector), then ReLU if asked: eight outputs at a
// time, so eight independent multiply-add chains fill the pipeline.
auto dense = [](const vf* in, int n_in, const float* w, int n_out, vf* out, bool relu) {
    int u = 0;
    for (; u + 8 <= n_out; u += 8) {
        vf a0 = out[u], a1 = out[u + 1], a2 = out[u + 2], a3 = out[u + 3];
        vf a4 = out[u + 4], a5 = out[u + 5], a6 = out[u + 6], a7 = out[u + 7];
        for (int i = 0; i < n_in; ++i) {
            const vf x = in[i];
            const float* wr = w + (size_t)i * n_out + u;
            a0 += x * wr[0]; a1 += x * wr[1]; a2 += x * wr[2]; a3 += x * wr[3];
            a4 += x * wr[4]; a5 += x * wr[5]; a6 += x * wr[6]; a7 += x * wr[7];
        }
        out[u] = a0; out[u + 1] = a1; out[u + 2] = a2; out[u + 3] = a3;
        out[u + 4] = a4; out[u + 5] = a5; out[u + 6] = a6; out[u + 7] = a7;
    }
    for (; u < n_out; ++u) {
        vf a = out[u];
        for (int i = 0; i < n_in; ++i) a += in[i] * w[(size_t)i * n_out + u];
        out[u] = a;
    }
    if (relu) for (int k = 0; k < n_out; ++k) out[k] = out[k] > 0.0f ? out[k] : 0.0f;
};
auto run = [&](auto tag) {
""" + _WIDTH + r"""
    int* kept = &wp::index(kept_scratch, 0);
    int base = 0;  // query rows written so far (the targets' primitives follow one another)
    for (int t = 0; t < target_in.shape[0]; ++t) {
        const float* point = &wp::index(target_points, t, 0);
        float part[MAX_UNITS];  // the first layer's value from x_target t, the bias included
        for (int u = 0; u < units; ++u) part[u] = wp::index(first_b, u);
        for (int j = 0; j < dof; ++j) {
            const float x = wp::index(target_in, t, j);
            for (int u = 0; u < units; ++u) part[u] += x * wp::index(target_w, j, u);
        }
        // The grids this target's primitives come from: all, or those within `near` of a projection point.
        int kept_count = 0;
        for (int g0 = 0; g0 < num_grids; g0 += 8) {
            const int lanes = num_grids - g0 < 8 ? num_grids - g0 : 8;
            if (near2 < 0.0f) {
                for (int w = 0; w < lanes; ++w) kept[kept_count++] = g0 + w;
                continue;
            }
            const vf cx = load(&wp::index(grid_center, 0, g0)), cy = load(&wp::index(grid_center, 1, g0));
            const vf cz = load(&wp::index(grid_center, 2, g0));
            vf nearest = 3.0e38f;
            for (int p = 0; p < projections; ++p) {
                const vf dx = cx - point[3 * p], dy = cy - point[3 * p + 1], dz = cz - point[3 * p + 2];
                nearest = __builtin_elementwise_min(nearest, dx * dx + dy * dy + dz * dz);
            }
            for (int w = 0; w < lanes; ++w)
                if (nearest[w] <= near2) kept[kept_count++] = g0 + w;
        }
        for (int i0 = 0; i0 < kept_count; i0 += 8) {
            int grid[8];  // the 8 grids of this step (the last one repeated past the end)
            for (int w = 0; w < 8; ++w) grid[w] = kept[i0 + w < kept_count ? i0 + w : kept_count - 1];
            vf in[3 + MAX_PROJ];  // [v, x_proj] of 8 grids
            vf cx, cy, cz;
            for (int w = 0; w < 8; ++w) {
                cx[w] = wp::index(grid_center, 0, grid[w]);
                cy[w] = wp::index(grid_center, 1, grid[w]);
                cz[w] = wp::index(grid_center, 2, grid[w]);
            }
            in[0] = cx; in[1] = cy; in[2] = cz;
            for (int p = 0; p < projections; ++p) {
                const vf dx = cx - point[3 * p], dy = cy - point[3 * p + 1], dz = cz - point[3 * p + 2];
                const vf d2 = dx * dx + dy * dy + dz * dz;
                in[3 + p] = __builtin_elementwise_sqrt(d2);
            }
            vf ha[MAX_UNITS], hb[MAX_UNITS];
            vf* h = ha;
            vf* next = hb;
            for (int u = 0; u < units; ++u) h[u] = part[u];
            for (int w = 0; w < 8 && i0 + 8 + w < kept_count; ++w) {  // the next grids' rows on their way
                const float* next_part = table + (size_t)wp::index(grid_row, kept[i0 + 8 + w]) * table_stride;
                for (int c = 0; c < units; c += 16) __builtin_prefetch(next_part + c);
            }
            for (int w = 0; w < 8; ++w) {  // the grids' occupancy parts, gathered from the code table
                const float* part = table + (size_t)wp::index(grid_row, grid[w]) * table_stride;
                for (int u = 0; u < units; ++u) h[u][w] += part[u];
            }
            dense(in, 3 + projections, &wp::index(first_w, 0, 0), units, h, layers > 0 || output_relu);
            for (int l = 0; l < layers; ++l) {
                const int n_in = wp::index(layer_dims, l, 0), n_out = wp::index(layer_dims, l, 1);
                const float* b = w_all + wp::index(layer_dims, l, 3);
                for (int u = 0; u < n_out; ++u) next[u] = b[u];
                dense(h, n_in, w_all + wp::index(layer_dims, l, 2), n_out, next, l < layers - 1 || output_relu);
                vf* swap = h;
                h = next;
                next = swap;
            }
            for (int j = 0; j < latent; ++j) next[j] = h[j] - wp::index(basis_mean, j);
            vf z[MAX_UNITS];
            for (int k = 0; k < latent; ++k) z[k] = 0.0f;
            dense(next, latent, &wp::index(basis, 0, 0), latent, z, false);
            const int lanes = kept_count - i0 < 8 ? kept_count - i0 : 8;
            for (int w = 0; w < lanes; ++w) {
                float* row = &wp::index(query_out, base + i0 + w, 0);
                for (int k = 0; k < width; ++k) row[k] = k < latent ? z[k][w] : 0.0f;
            }
        }
        base += kept_count;
    }
    wp::index(count_out, 0) = base;
};
""" + _DISPATCH.format(width="query_out.shape[1]", ret="")))
def embed_queries(first_w: wp.array2d(dtype=float), target_w: wp.array2d(dtype=float), first_b: wp.array(dtype=float),
                  layer_w: wp.array(dtype=float),
                  layer_dims: wp.array2d(dtype=wp.int32), output_relu: int, basis_mean: wp.array(dtype=float),
                  basis: wp.array2d(dtype=float), code_table: wp.array2d(dtype=float),
                  grid_row: wp.array(dtype=wp.int32), grid_center: wp.array2d(dtype=float), num_grids: int,
                  target_in: wp.array2d(dtype=float), target_points: wp.array2d(dtype=float), near2: float,
                  kept_scratch: wp.array(dtype=wp.int32), query_out: wp.array2d(dtype=float),
                  count_out: wp.array(dtype=wp.int32)):
    """query_out: the latent points of target t's primitives (grid g with x_target t, in the basis), target
    after target in grid order, over the grids within sqrt(near2) of one of t's projection points (near2 < 0:
    every grid); count_out[0]: how many rows."""
    ...


@wp.kernel
def embed_kernel(
    # Model
    first_w: wp.array2d(dtype=float),
    target_w: wp.array2d(dtype=float),
    first_b: wp.array(dtype=float),
    layer_w: wp.array(dtype=float),
    layer_dims: wp.array2d(dtype=wp.int32),
    output_relu: int,
    basis_mean: wp.array(dtype=float),
    basis: wp.array2d(dtype=float),
    code_table: wp.array2d(dtype=float),
    # In
    grid_row: wp.array(dtype=wp.int32),
    grid_center: wp.array2d(dtype=float),
    num_grids: int,
    target_in: wp.array2d(dtype=float),
    target_points: wp.array2d(dtype=float),
    near2: float,
    # Scratch
    kept_scratch: wp.array(dtype=wp.int32),
    # Out
    query_out: wp.array2d(dtype=float),
    count_out: wp.array(dtype=wp.int32),
):
    """One thread: `embed_queries`.

    first_w[i, u]: the first layer's weights on [v (3), x_proj (P)] (the standardisation folded in);
    code_table[grid_row[g], u]: its value from grid g's occupancy code (grid_row and the centres
    grid_center[:, g] padded to a multiple of 8 grids, the padding any valid row); target_w[j, u] and
    first_b[u]: its weights on x_target (D) and its bias; target_in[t]: x_target t; target_points[t]: t's
    projection points (x, y, z each); near2: the squared distance from a grid centre to t's nearest
    projection point within which the grid gives t a primitive (< 0: every grid), kept_scratch: room for a
    target's grids (num_grids);
    layer_dims[l] = (inputs, outputs, weight offset, bias offset) into layer_w (row-major weights);
    the latent point z goes out as (z - basis_mean) @ basis, zero-padded to the row width.
    """
    embed_queries(first_w, target_w, first_b, layer_w, layer_dims, output_relu, basis_mean, basis, code_table,
                  grid_row, grid_center, num_grids, target_in, target_points, near2, kept_scratch, query_out, count_out)


@wp.func
def near_embed(encoder: EncoderArrays, key_in: wp.array2d(dtype=wp.int64), code_in: wp.array(dtype=wp.uint64),
               num_grids: int, side: wp.float64, point_in: wp.array(dtype=wp.vec3), num_points: int, select2: float,
               code_limit: int, target_in: wp.array2d(dtype=float), target_points: wp.array2d(dtype=float),
               near2: float, key_inout: wp.array(dtype=wp.uint64), key_row_inout: wp.array(dtype=wp.int32),
               filled_inout: wp.array(dtype=wp.int32), table_inout: wp.array2d(dtype=float),
               kept_code: wp.array(dtype=wp.uint64), grid_row: wp.array(dtype=wp.int32),
               grid_center: wp.array2d(dtype=float), kept_scratch: wp.array(dtype=wp.int32),
               query_out: wp.array2d(dtype=float), count_out: wp.array(dtype=wp.int32)):
    """`near_embed_kernel`'s work (also inside `near_retrieve_kernel`)."""
    kept = primitives.select_near_grids(key_in, code_in, num_grids, side, point_in, num_points, select2,
                                        grid_center, kept_code)
    count_out[0] = 0
    count_out[1] = kept
    if kept > 0:
        if assign_code_rows(encoder.conv_w, encoder.conv_b, encoder.code_w, kept_code, kept, code_limit, key_inout,
                            key_row_inout, filled_inout, table_inout, grid_row) == 0:
            count_out[0] = -1
        else:
            for k in range(kept, wp.max(((kept + 7) // 8) * 8, 8)):
                grid_row[k] = grid_row[0]
            embed_queries(encoder.first_w, encoder.target_w, encoder.first_b, encoder.layer_w, encoder.layer_dims,
                          encoder.output_relu, encoder.basis_mean, encoder.basis, table_inout, grid_row, grid_center,
                          kept, target_in, target_points, near2, kept_scratch, query_out, count_out)


@wp.kernel
def near_embed_kernel(
    # Model
    encoder: EncoderArrays,
    # In
    key_in: wp.array2d(dtype=wp.int64),
    code_in: wp.array(dtype=wp.uint64),
    num_grids: int,
    side: wp.float64,
    point_in: wp.array(dtype=wp.vec3),
    num_points: int,
    select2: float,
    code_limit: int,
    target_in: wp.array2d(dtype=float),
    target_points: wp.array2d(dtype=float),
    near2: float,
    # In/Out (the encoder's kept codes, as `code_rows_kernel`)
    key_inout: wp.array(dtype=wp.uint64),
    key_row_inout: wp.array(dtype=wp.int32),
    filled_inout: wp.array(dtype=wp.int32),
    table_inout: wp.array2d(dtype=float),
    # Scratch (num_grids + 8 rows)
    kept_code: wp.array(dtype=wp.uint64),
    grid_row: wp.array(dtype=wp.int32),
    grid_center: wp.array2d(dtype=float),
    kept_scratch: wp.array(dtype=wp.int32),
    # Out
    query_out: wp.array2d(dtype=float),
    count_out: wp.array(dtype=wp.int32),  # [query rows (-1: the code table reached code_limit), grids kept]
):
    """One thread: a near query's local grids to its query rows in one launch, as the three launches of
    `primitives.near_grids_kernel` (within sqrt(select2) of point_in), `code_rows_kernel` and
    `embed_kernel` give them (the grids' rows padded to 8 with their first)."""
    near_embed(encoder, key_in, code_in, num_grids, side, point_in, num_points, select2, code_limit, target_in,
               target_points, near2, key_inout, key_row_inout, filled_inout, table_inout, kept_code, grid_row,
               grid_center, kept_scratch, query_out, count_out)


@wp.func_native(CUDA_GUARD.format(cuda="", cpu=_HEAD + r"""
int* counts = &wp::index(counts_out, 0);
for (int c = 0; c < counts_out.shape[0]; ++c) counts[c] = 0;
const int db_nodes = db_count, nq = num_queries;
unsigned int* bits = (unsigned int*)&wp::index(hitbits_scratch, 0);
unsigned char* done = (unsigned char*)&wp::index(done_scratch, 0);
for (int i = 0; i < db_nodes; ++i) { bits[i] = 0u; done[i] = 0; }
const int* dinfo = &wp::index(db_info, 0, 0);
const float* dlo_all = &wp::index(db_lo, 0, 0);
const float* dhi_all = &wp::index(db_hi, 0, 0);
const int stride = (int)(db_column.strides[0] / sizeof(float));
const float* col0 = &wp::index(db_column, 0, 0);
int* qinfo = &wp::index(q_info, 0, 0);
float* qlo_all = &wp::index(q_lo, 0, 0);
float* qhi_all = &wp::index(q_hi, 0, 0);
float* qpt = &wp::index(query_inout, 0, 0);
float* q_reach = &wp::index(q_reach_scratch, 0);
int* q_group = &wp::index(q_group_scratch, 0);
int* stack = &wp::index(stack_scratch, 0, 0);
const vi lane = {0, 1, 2, 3, 4, 5, 6, 7};
int pairs = 0, evals = 0;
auto run = [&](auto tag) {
""" + _WIDTH + _BUILD + r"""
    // The queries' tree (their rows reordered in place). A leaf's representative, the query nearest
    // its box centre, moves to the leaf's first row; q_reach[leaf] = (r + the farthest member's
    // distance from it)^2, widened: no member lies within r of a point beyond it.
    const int q_nodes = build(qpt, nullptr, &wp::index(q_tmp, 0, 0), nullptr, nq, query_group, qinfo, qlo_all, qhi_all,
                              q_info.shape[0]);
    const float r = __builtin_sqrtf(r2);
    for (int node = 0; node < q_nodes; ++node) {
        if (qinfo[4 * node + 2] >= 0) continue;
        const int start = qinfo[4 * node], end = qinfo[4 * node + 1];
        vf centre[nv];
        for (int c = 0; c < nv; ++c)
            centre[c] = 0.5f * (load(qlo_all + (size_t)node * width + 8 * c)
                                + load(qhi_all + (size_t)node * width + 8 * c));
        int best = start;
        float best2 = 3.0e38f;
        for (int i = start; i < end; ++i) {
            vf acc = 0.0f;
            for (int c = 0; c < nv; ++c) {
                const vf d = load(qpt + (size_t)i * width + 8 * c) - centre[c];
                acc += d * d;
            }
            const float d2 = hsum(acc);
            if (d2 < best2) { best2 = d2; best = i; }
        }
        for (int c = 0; c < nv; ++c) {
            const vf a = load(qpt + (size_t)start * width + 8 * c), b = load(qpt + (size_t)best * width + 8 * c);
            store(qpt + (size_t)start * width + 8 * c, b);
            store(qpt + (size_t)best * width + 8 * c, a);
        }
        float far2 = 0.0f;
        for (int i = start + 1; i < end; ++i) {
            vf acc = 0.0f;
            for (int c = 0; c < nv; ++c) {
                const vf d = load(qpt + (size_t)i * width + 8 * c) - load(qpt + (size_t)start * width + 8 * c);
                acc += d * d;
            }
            const float d2 = hsum(acc);
            far2 = d2 > far2 ? d2 : far2;
        }
        const float reach = r + __builtin_sqrtf(far2);
        q_reach[start] = reach * reach * (1.0f + 1.0e-5f) + 1.0e-6f;
        q_group[start] = end;
    }

    const float prune2 = r2 * (1.0f + 1.0e-5f), whole2 = r2 * (1.0f - 1.0e-5f);
    auto box_min2 = [&](int qn, int dn) -> float {
        vf acc = 0.0f;
        for (int c = 0; c < nv; ++c) {
            const vf qlo = load(qlo_all + (size_t)qn * width + 8 * c), qhi = load(qhi_all + (size_t)qn * width + 8 * c);
            const vf dlo = load(dlo_all + (size_t)dn * width + 8 * c), dhi = load(dhi_all + (size_t)dn * width + 8 * c);
            vf gap = dlo - qhi;
            const vf g2 = qlo - dhi;
            gap = g2 > gap ? g2 : gap;
            gap = gap > 0.0f ? gap : 0.0f;
            acc += gap * gap;
        }
        return hsum(acc);
    };
    auto box_max2 = [&](int qn, int dn) -> float {
        vf acc = 0.0f;
        for (int c = 0; c < nv; ++c) {
            const vf qlo = load(qlo_all + (size_t)qn * width + 8 * c), qhi = load(qhi_all + (size_t)qn * width + 8 * c);
            const vf dlo = load(dlo_all + (size_t)dn * width + 8 * c), dhi = load(dhi_all + (size_t)dn * width + 8 * c);
            vf far = dhi - qlo;
            const vf f2 = qhi - dlo;
            far = f2 > far ? f2 : far;
            acc += far * far;
        }
        return hsum(acc);
    };
    // A database node is done once every point below it is within r of a query; so is a parent of
    // two done children.
    auto mark_done = [&](int node) {
        done[node] = 1;
        while (dinfo[4 * node + 3] >= 0) {
            const int parent = dinfo[4 * node + 3], first = dinfo[4 * parent + 2];
            if (done[parent] || !(done[first] && done[first + 1])) break;
            done[parent] = 1;
            node = parent;
        }
    };
    // Depth first, the nearer pairs on top; a pop pushes at most four pairs, so a stack of three pairs
    // per node of both trees (the callers size it) never fills.
    int top = 0;
    if (q_nodes > 0 && db_nodes > 0 && box_min2(0, 0) < prune2) { stack[0] = 0; stack[1] = 0; top = 1; }
    while (top > 0) {
        --top;
        const int qn = stack[2 * top], dn = stack[2 * top + 1];
        const int dparent = dinfo[4 * dn + 3];
        if (done[dn] || (dparent >= 0 && done[dparent])) continue;
        ++pairs;
        const int dfirst = dinfo[4 * dn + 2];
        if (dfirst >= 0 && box_max2(qn, dn) < whole2) { mark_done(dn); continue; }
        const int qfirst = qinfo[4 * qn + 1] - qinfo[4 * qn] <= query_leaf ? -1 : qinfo[4 * qn + 2];
        if (qfirst < 0 && dfirst < 0) {
            const int start = dinfo[4 * dn], end = dinfo[4 * dn + 1];
            const int qstart = qinfo[4 * qn], qend = qinfo[4 * qn + 1];
            const unsigned int full = end - start >= 32 ? 0xffffffffu : ((1u << (end - start)) - 1u);
            unsigned int hit = bits[dn];
            for (int j = start; j < end; j += 8) {
                const int shift = j - start;
                const vi todo = ((((vi)(int)((full & ~hit) >> shift)) >> lane) & 1) != 0;
                if (!__builtin_reduce_or(todo)) continue;
                vf x[width];  // the block's 8 points, one vector per coordinate
                for (int k = 0; k < width; ++k) x[k] = load(col0 + (size_t)k * stride + j);
                // Squared distances to q, for the lanes in mask, or nothing (false) when the leading
                // (widest) axes already put every such lane at `bound` or beyond.
                auto distance = [&](const float* q, float bound, vi mask, vf& d) -> bool {
                    d = 0.0f;
                    for (int k = 0; k < 3; ++k) { const vf diff = x[k] - q[k]; d += diff * diff; }
                    if (!__builtin_reduce_or((d < bound) & mask)) return false;
                    for (int k = 3; k < width; ++k) { const vf diff = x[k] - q[k]; d += diff * diff; }
                    return true;
                };
                vi got = 0;
                for (int g = qstart; g < qend && __builtin_reduce_or(todo & ~got); g = q_group[g]) {
                    vf d;
                    ++evals;
                    if (!distance(qpt + (size_t)g * width, q_reach[g], todo & ~got, d)) continue;
                    got |= (d < r2) & todo;
                    const vi open = todo & ~got & (d < q_reach[g]);
                    if (__builtin_reduce_or(open))
                        for (int i = g + 1; i < q_group[g]; ++i) {
                            vf e;
                            ++evals;
                            if (!distance(qpt + (size_t)i * width, r2, open & ~got, e)) continue;
                            got |= (e < r2) & open;
                            if (!__builtin_reduce_or(open & ~got)) break;
                        }
                }
                for (int w = 0; w < 8; ++w) if (got[w]) hit |= 1u << (shift + w);
            }
            bits[dn] = hit;
            if (hit == full) mark_done(dn);
            continue;
        }
        if (qfirst >= 0 && dfirst >= 0) {  // both inner nodes: their four child pairs, the nearest on top
            int pq[4] = {qfirst, qfirst, qfirst + 1, qfirst + 1}, pd[4] = {dfirst, dfirst + 1, dfirst, dfirst + 1};
            float pdist[4];
            for (int m = 0; m < 4; ++m) pdist[m] = box_min2(pq[m], pd[m]);
            for (int m = 1; m < 4; ++m)
                for (int l = m; l > 0 && pdist[l] > pdist[l - 1]; --l) {
                    const float t = pdist[l];
                    pdist[l] = pdist[l - 1];
                    pdist[l - 1] = t;
                    int a = pq[l];
                    pq[l] = pq[l - 1];
                    pq[l - 1] = a;
                    a = pd[l];
                    pd[l] = pd[l - 1];
                    pd[l - 1] = a;
                }
            for (int m = 0; m < 4; ++m)
                if (pdist[m] < prune2) { stack[2 * top] = pq[m]; stack[2 * top + 1] = pd[m]; ++top; }
            continue;
        }
        const bool split_db = qfirst < 0;  // one leaf: split the other node
        const int a_q = split_db ? qn : qfirst, b_q = split_db ? qn : qfirst + 1;
        const int a_d = split_db ? dfirst : dn, b_d = split_db ? dfirst + 1 : dn;
        const float a2 = box_min2(a_q, a_d), b2 = box_min2(b_q, b_d);
        const bool a_near = a2 <= b2;
        const int far_q = a_near ? b_q : a_q, far_d = a_near ? b_d : a_d, near_q = a_near ? a_q : b_q;
        const int near_d = a_near ? a_d : b_d;
        if ((a_near ? b2 : a2) < prune2) { stack[2 * top] = far_q; stack[2 * top + 1] = far_d; ++top; }
        if ((a_near ? a2 : b2) < prune2) { stack[2 * top] = near_q; stack[2 * top + 1] = near_d; ++top; }
    }
    // Whole nodes hand "done" down to their leaves (parents precede children).
    for (int node = 1; node < db_nodes; ++node) if (done[dinfo[4 * node + 3]]) done[node] = 1;
};
""" + _DISPATCH.format(width="query_inout.shape[1]", ret="") + r"""
// The retrieved entries (an entry's primitive: a leaf and a bit) and their distinct sample rows.
unsigned char* mark = (unsigned char*)&wp::index(sample_scratch, 0);
const int num_samples = sample_scratch.shape[0];
for (int s = 0; s < num_samples; ++s) mark[s] = 0;
int* entries = &wp::index(entries_out, 0);
int ne = 0;
for (int e = 0; e < entry_leaf.shape[0]; ++e) {
    const int leaf = wp::index(entry_leaf, e);
    if (done[leaf] || ((bits[leaf] >> wp::index(entry_bit, e)) & 1u)) {
        entries[ne++] = e;
        mark[wp::index(entry_sample, e)] = 1;
    }
}
int* rows = &wp::index(rows_out, 0);
int nr = 0;
for (int s = 0; s < num_samples; ++s) if (mark[s]) rows[nr++] = s;
counts[0] = nr;
counts[1] = ne;
counts[2] = pairs;
counts[3] = evals;
"""))
def radius_union(db_info: wp.array2d(dtype=wp.int32), db_lo: wp.array2d(dtype=float), db_hi: wp.array2d(dtype=float),
                 db_count: int, db_column: wp.array2d(dtype=float), entry_leaf: wp.array(dtype=wp.int32),
                 entry_bit: wp.array(dtype=wp.int32), entry_sample: wp.array(dtype=wp.int32), num_queries: int,
                 query_leaf: int, query_group: int, r2: float, q_tmp: wp.array2d(dtype=float),
                 q_info: wp.array2d(dtype=wp.int32),
                 q_lo: wp.array2d(dtype=float), q_hi: wp.array2d(dtype=float), q_reach_scratch: wp.array(dtype=float),
                 q_group_scratch: wp.array(dtype=wp.int32), stack_scratch: wp.array2d(dtype=wp.int32),
                 hitbits_scratch: wp.array(dtype=wp.uint32),
                 done_scratch: wp.array(dtype=wp.int8), sample_scratch: wp.array(dtype=wp.int8),
                 query_inout: wp.array2d(dtype=float), rows_out: wp.array(dtype=wp.int32),
                 entries_out: wp.array(dtype=wp.int32), counts_out: wp.array(dtype=wp.int32)):
    """The union kernel's work (see `union_kernel`)."""
    ...


@wp.kernel
def union_kernel(
    # Model
    db_info: wp.array2d(dtype=wp.int32),
    db_lo: wp.array2d(dtype=float),
    db_hi: wp.array2d(dtype=float),
    db_count: int,
    db_column: wp.array2d(dtype=float),
    entry_leaf: wp.array(dtype=wp.int32),
    entry_bit: wp.array(dtype=wp.int32),
    entry_sample: wp.array(dtype=wp.int32),
    # In
    num_queries: int,
    query_leaf: int,
    query_group: int,
    r2: float,
    # Scratch
    q_tmp: wp.array2d(dtype=float),
    q_info: wp.array2d(dtype=wp.int32),
    q_lo: wp.array2d(dtype=float),
    q_hi: wp.array2d(dtype=float),
    q_reach_scratch: wp.array(dtype=float),
    q_group_scratch: wp.array(dtype=wp.int32),
    stack_scratch: wp.array2d(dtype=wp.int32),
    hitbits_scratch: wp.array(dtype=wp.uint32),
    done_scratch: wp.array(dtype=wp.int8),
    sample_scratch: wp.array(dtype=wp.int8),
    # Out
    query_inout: wp.array2d(dtype=float),
    rows_out: wp.array(dtype=wp.int32),
    entries_out: wp.array(dtype=wp.int32),
    counts_out: wp.array(dtype=wp.int32),
):
    """One thread: the database primitives within sqrt(r2) of any of query_inout's first num_queries rows
    (reordered), then entries_out: the entries (in order) whose primitive that is, entry e's primitive
    being bit entry_bit[e] of database leaf entry_leaf[e]; rows_out: their distinct entry_sample values
    (ascending, below sample_scratch's length); counts_out = (rows, entries, node pairs visited, SIMD
    distance evaluations). The database tree (`build_tree_kernel`, leaves of at most 32) gives db_info,
    db_lo, db_hi (db_count nodes) and db_column[k, i] (coordinate k of the i-th point in leaf order,
    padded by 8); stack_scratch holds 3 * (q_info's rows + db_count) + 1 pairs.
    """
    radius_union(db_info, db_lo, db_hi, db_count, db_column, entry_leaf, entry_bit, entry_sample, num_queries,
                 query_leaf, query_group, r2, q_tmp, q_info, q_lo, q_hi, q_reach_scratch, q_group_scratch,
                 stack_scratch,
                 hitbits_scratch, done_scratch,
                 sample_scratch, query_inout, rows_out, entries_out, counts_out)


@wp.kernel
def near_retrieve_kernel(
    # Model (the encoder, as `near_embed_kernel`; the database, as `union_kernel`)
    encoder: EncoderArrays,
    db_info: wp.array2d(dtype=wp.int32),
    db_lo: wp.array2d(dtype=float),
    db_hi: wp.array2d(dtype=float),
    db_count: int,
    db_column: wp.array2d(dtype=float),
    entry_leaf: wp.array(dtype=wp.int32),
    entry_bit: wp.array(dtype=wp.int32),
    entry_sample: wp.array(dtype=wp.int32),
    # In (the grids and points: `primitives.goal_blocks_kernel`'s outputs)
    key_in: wp.array2d(dtype=wp.int64),
    code_in: wp.array(dtype=wp.uint64),
    grid_count_in: wp.array(dtype=wp.int32),  # [0]: grids in key_in / code_in
    side: wp.float64,
    point_in: wp.array(dtype=wp.vec3),
    select2: float,
    code_limit: int,
    target_in: wp.array2d(dtype=float),
    target_points: wp.array2d(dtype=float),
    near2: float,
    query_leaf: int,
    query_group: int,
    r2: float,
    # In/Out (the encoder's kept codes, as `code_rows_kernel`)
    key_inout: wp.array(dtype=wp.uint64),
    key_row_inout: wp.array(dtype=wp.int32),
    filled_inout: wp.array(dtype=wp.int32),
    table_inout: wp.array2d(dtype=float),
    # Scratch (as `near_embed_kernel`'s and `union_kernel`'s)
    kept_code: wp.array(dtype=wp.uint64),
    grid_row: wp.array(dtype=wp.int32),
    grid_center: wp.array2d(dtype=float),
    kept_scratch: wp.array(dtype=wp.int32),
    q_tmp: wp.array2d(dtype=float),
    q_info: wp.array2d(dtype=wp.int32),
    q_lo: wp.array2d(dtype=float),
    q_hi: wp.array2d(dtype=float),
    q_reach_scratch: wp.array(dtype=float),
    q_group_scratch: wp.array(dtype=wp.int32),
    stack_scratch: wp.array2d(dtype=wp.int32),
    hitbits_scratch: wp.array(dtype=wp.uint32),
    done_scratch: wp.array(dtype=wp.int8),
    sample_scratch: wp.array(dtype=wp.int8),
    # Out
    query_out: wp.array2d(dtype=float),
    embed_count_out: wp.array(dtype=wp.int32),  # as `near_embed_kernel`'s count_out
    rows_out: wp.array(dtype=wp.int32),
    entries_out: wp.array(dtype=wp.int32),
    counts_out: wp.array(dtype=wp.int32),  # as `union_kernel`'s (zero without query rows)
):
    """One thread: one target's near query from its grids to the retrieved sample rows, as `near_embed_kernel`
    and then `union_kernel` over the query rows it wrote give them (nothing where the code table reached
    code_limit: embed_count_out[0] = -1)."""
    for c in range(counts_out.shape[0]):
        counts_out[c] = 0
    embed_count_out[0] = 0
    embed_count_out[1] = 0
    if grid_count_in[0] > 0:
        near_embed(encoder, key_in, code_in, grid_count_in[0], side, point_in, point_in.shape[0], select2, code_limit,
                   target_in, target_points, near2, key_inout, key_row_inout, filled_inout, table_inout, kept_code,
                   grid_row, grid_center, kept_scratch, query_out, embed_count_out)
    if embed_count_out[0] > 0:
        radius_union(db_info, db_lo, db_hi, db_count, db_column, entry_leaf, entry_bit, entry_sample,
                     embed_count_out[0], query_leaf, query_group, r2, q_tmp, q_info, q_lo, q_hi, q_reach_scratch,
                     q_group_scratch, stack_scratch, hitbits_scratch, done_scratch, sample_scratch, query_out, rows_out,
                     entries_out, counts_out)
