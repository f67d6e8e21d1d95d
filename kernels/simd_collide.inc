// CPU SIMD core of firewarp's collision check: 8 configurations at once, one per vector lane.
//
// Inserted (by kernels/collide.py) at the top of the native snippets `simd_segment_free` and
// `simd_states_valid`; it defines `collide_block(q, stop_when_all)`, which returns the bitmask of lanes
// in collision (joint limits, environment primitives, self-collision) for the configurations q[j][lane].
// The tests are those of `config_valid` in collide.py, in the same order, with the same culls:
// Warp's code generator keeps scalar code scalar, while clang's vector types turn each test into one
// AVX instruction over 8 configurations (scripts/bench_collision.py: 6.2x the edges per second of the
// Warp path, 2.9x the random states, whose lanes diverge). Plain C++ with clang vector extensions:
// the snippets guard it out of CUDA builds, and EnvArrays.native is 0 on CUDA devices.
typedef float vf __attribute__((ext_vector_type(8)));
typedef int vi __attribute__((ext_vector_type(8)));
// The robot-specialised forward kinematics: link rotations (row-major), positions and bounding-sphere
// centres of the links with spheres, and placed[l] = false for every link with geometry.
typedef void (*SimdFk)(const vf* q, vf (*link_rot)[9], vf (*link_pos)[3], vf (*bound_world)[3], bool* placed);
// SIMD_MAX_LINKS, SIMD_MAX_SPHERES and SIMD_MAX_DOF are defined ahead of this text by collide.py.
// Bitmask of the lanes set in m (all bits of a set lane are 1): one movemask instruction with AVX.
#if defined(__AVX__)
auto lanes = [](vi m) -> int { return __builtin_ia32_movmskps256((__attribute__((vector_size(32))) float)m); };
#else
const vi lane_bit = {1, 2, 4, 8, 16, 32, 64, 128};
auto lanes = [&](vi m) -> int { return __builtin_reduce_or(m & lane_bit); };
#endif

//#insert simd_sincos.inc (vsincos; collide.py inserts the file here)

// Signed distance of the lanes' points (local frame of the primitive) <= r, as in primitive_distance.
auto prim_within = [](int kind, const wp::vec3& size, vf x, vf y, vf z, vf r) -> vi {
    const vf zero = 0.0f;
    if (kind == 0) {  // box
        vf dx = __builtin_elementwise_abs(x) - size[0];
        vf dy = __builtin_elementwise_abs(y) - size[1];
        vf dz = __builtin_elementwise_abs(z) - size[2];
        vf ox = __builtin_elementwise_max(dx, zero), oy = __builtin_elementwise_max(dy, zero);
        vf oz = __builtin_elementwise_max(dz, zero);
        // Signed distance <= r (r > 0): inside, or the outside distance within r; no square root.
        return ox * ox + oy * oy + oz * oz <= r * r;
    }
    if (kind == 1) {  // cylinder along local z
        vf dr = __builtin_elementwise_sqrt(x * x + y * y) - size[0];
        vf dz = __builtin_elementwise_abs(z) - size[1];
        vf orr = __builtin_elementwise_max(dr, zero), oz = __builtin_elementwise_max(dz, zero);
        vf inside = __builtin_elementwise_min(__builtin_elementwise_max(dr, dz), zero);
        return __builtin_elementwise_sqrt(orr * orr + oz * oz) + inside <= r;
    }
    return __builtin_elementwise_sqrt(x * x + y * y + z * z) - size[0] <= r;  // sphere
};

auto field_at = [&](float px, float py, float pz) -> float {
    float gx = (px - env.field_origin[0]) * env.field_inv_voxel;
    float gy = (py - env.field_origin[1]) * env.field_inv_voxel;
    float gz = (pz - env.field_origin[2]) * env.field_inv_voxel;
    int i = (int)wp::floor(gx), j = (int)wp::floor(gy), k = (int)wp::floor(gz);
    if (i < 0 || j < 0 || k < 0 || i >= env.field.shape[1] - 1 || j >= env.field.shape[2] - 1 || k >= env.field.shape[3] - 1)
        return 1.0e6f;  // outside the grid: free space (FAR)
    float fx = gx - (float)i, fy = gy - (float)j, fz = gz - (float)k;
    const wp::array_t<float>& f = env.field;
    float c00 = wp::lerp(wp::index(f, e, i, j, k), wp::index(f, e, i + 1, j, k), fx);
    float c10 = wp::lerp(wp::index(f, e, i, j + 1, k), wp::index(f, e, i + 1, j + 1, k), fx);
    float c01 = wp::lerp(wp::index(f, e, i, j, k + 1), wp::index(f, e, i + 1, j, k + 1), fx);
    float c11 = wp::lerp(wp::index(f, e, i, j + 1, k + 1), wp::index(f, e, i + 1, j + 1, k + 1), fx);
    return wp::lerp(wp::lerp(c00, c10, fy), wp::lerp(c01, c11, fy), fz);
};

auto is_identity = [](const float* m) {
    return m[0] == 1.0f && m[4] == 1.0f && m[8] == 1.0f && m[1] == 0.0f && m[2] == 0.0f && m[3] == 0.0f
        && m[5] == 0.0f && m[6] == 0.0f && m[7] == 0.0f;
};

vf link_rot[SIMD_MAX_LINKS][9];
vf link_pos[SIMD_MAX_LINKS][3];
vf bound_world[SIMD_MAX_LINKS][3];
vf sphere_world[SIMD_MAX_SPHERES][3];
bool placed[SIMD_MAX_LINKS];

auto place_link = [&](int l) {
    if (placed[l]) return;
    placed[l] = true;
    for (int s = robot.link_sphere_start.data[l]; s < robot.link_sphere_start.data[l + 1]; ++s) {
        wp::vec3 c = robot.sphere_center.data[s];
        for (int r = 0; r < 3; ++r)
            sphere_world[s][r] = link_rot[l][3 * r] * c[0] + link_rot[l][3 * r + 1] * c[1] + link_rot[l][3 * r + 2] * c[2] + link_pos[l][r];
    }
};

auto collide_block = [&](const vf* q, bool stop_when_all) -> int {
    auto stop = [&](int m) { return stop_when_all ? m == 0xff : m != 0; };
    int hit = 0;
    for (int j = 0; j < robot.dof; ++j)
        hit |= lanes((q[j] < robot.lower.data[j]) | (q[j] > robot.upper.data[j]));
    if (stop(hit)) return hit;

    // Forward kinematics (as fk_links): parent pose * joint origin * joint motion. The robot's own
    // straight-line code where upload made it (kernels/specialize.py `simd_fk_source`: ~20% of a
    // free configuration's check), else the tables: identity origin rotations and joint axes along
    // a coordinate axis (all of the Fetch's) take short paths.
    const int num_links = robot.num_links;
    if (robot.simd_fk != 0)
        reinterpret_cast<SimdFk>(robot.simd_fk)(q, link_rot, link_pos, bound_world, placed);
    for (int l = 0; l < num_links && robot.simd_fk == 0; ++l) {
        if (!robot.link_has_geometry.data[l]) continue;  // nothing below it is ever tested
        const float* o = &robot.link_origin_rot.data[l].data[0][0];
        const wp::vec3 op = robot.link_origin.data[l].p;
        vf* rot = link_rot[l];
        int parent = robot.link_parent.data[l];
        if (parent >= 0) {
            const vf* pr = link_rot[parent];
            if (is_identity(o)) {
                for (int i = 0; i < 9; ++i) rot[i] = pr[i];
            } else {
                for (int r = 0; r < 3; ++r)
                    for (int c = 0; c < 3; ++c) rot[3 * r + c] = pr[3 * r] * o[c] + pr[3 * r + 1] * o[3 + c] + pr[3 * r + 2] * o[6 + c];
            }
            for (int r = 0; r < 3; ++r)
                link_pos[l][r] = link_pos[parent][r] + pr[3 * r] * op[0] + pr[3 * r + 1] * op[1] + pr[3 * r + 2] * op[2];
        } else {
            for (int i = 0; i < 9; ++i) rot[i] = o[i];
            for (int r = 0; r < 3; ++r) link_pos[l][r] = op[r];
        }
        int qi = robot.link_q_index.data[l];
        if (qi >= 0) {
            const wp::vec3 axis = robot.link_axis.data[l];  // unit (put_robot)
            if (robot.link_joint_type.data[l] == 2) {  // prismatic: translate along the rotated axis
                for (int r = 0; r < 3; ++r)
                    link_pos[l][r] += (rot[3 * r] * axis[0] + rot[3 * r + 1] * axis[1] + rot[3 * r + 2] * axis[2]) * q[qi];
            } else {
                vf s, c;
                vsincos(q[qi], s, c);
                const int a = robot.link_axis_index.data[l];
                if (a >= 0) {  // about +-e_a: columns b, c of the rotation turn, column a stays
                    if (axis[a] < 0.0f) s = -s;
                    const int cb = (a + 1) % 3, cc = (a + 2) % 3;
                    for (int r = 0; r < 3; ++r) {
                        vf mb = rot[3 * r + cb], mc = rot[3 * r + cc];
                        rot[3 * r + cb] = c * mb + s * mc;
                        rot[3 * r + cc] = c * mc - s * mb;
                    }
                } else {  // Rodrigues' rotation about a general unit axis
                    vf k = 1.0f - c;
                    float ax = axis[0], ay = axis[1], az = axis[2];
                    vf jm[9] = {c + ax * ax * k, ax * ay * k - az * s, ax * az * k + ay * s,
                                ax * ay * k + az * s, c + ay * ay * k, ay * az * k - ax * s,
                                ax * az * k - ay * s, ay * az * k + ax * s, c + az * az * k};
                    vf m[9];
                    for (int i = 0; i < 9; ++i) m[i] = rot[i];
                    for (int r = 0; r < 3; ++r)
                        for (int cc = 0; cc < 3; ++cc)
                            rot[3 * r + cc] = m[3 * r] * jm[cc] + m[3 * r + 1] * jm[3 + cc] + m[3 * r + 2] * jm[6 + cc];
                }
            }
        }
        placed[l] = false;
        if (robot.link_sphere_start.data[l + 1] > robot.link_sphere_start.data[l]) {
            wp::vec3 bc = robot.link_bound_center.data[l];
            for (int r = 0; r < 3; ++r)
                bound_world[l][r] = rot[3 * r] * bc[0] + rot[3 * r + 1] * bc[1] + rot[3 * r + 2] * bc[2] + link_pos[l][r];
        }
    }

    // Environment, tip links first. Distance field: per-lane lookups (gathers), as field_distance.
    if (env.backend == 1) {
        for (int i = 0; i < robot.env_links.shape[0]; ++i) {
            const int l = robot.env_links.data[i];
            const int start = robot.link_sphere_start.data[l], end = robot.link_sphere_start.data[l + 1];
            if (end <= start) continue;
            const float bound = robot.link_bound_radius.data[l];
            vi near = 0;
            for (int w = 0; w < 8; ++w)
                near[w] = field_at(bound_world[l][0][w], bound_world[l][1][w], bound_world[l][2][w]) - env.field_margin > bound ? 0 : -1;
            if (!lanes(near)) continue;
            place_link(l);
            for (int s = start; s < end; ++s) {
                const float radius = robot.sphere_radius.data[s];
                vi touch = 0;
                for (int w = 0; w < 8; ++w)
                    if (near[w] && field_at(sphere_world[s][0][w], sphere_world[s][1][w], sphere_world[s][2][w]) - env.field_margin <= radius)
                        touch[w] = -1;
                hit |= lanes(touch);
                if (stop(hit)) return hit;
            }
        }
    }
    // Primitives: link bounding sphere vs primitive bounding sphere and box, then exact distances.
    const int k0 = env.backend == 1 ? 0 : env.prim_start.data[e];
    const int k1 = env.backend == 1 ? 0 : env.prim_start.data[e + 1];
    for (int i = 0; i < robot.env_links.shape[0]; ++i) {
        const int l = robot.env_links.data[i];
        const int start = robot.link_sphere_start.data[l], end = robot.link_sphere_start.data[l + 1];
        if (end <= start) continue;
        const float bound = robot.link_bound_radius.data[l];
        const vf* bw = bound_world[l];
        if (k1 > k0) {  // the environment's bounding box first: a link far from every primitive skips them all
            const wp::vec3 ec = env.env_bound_center.data[e], eh = env.env_bound_half.data[e];
            if (!lanes((__builtin_elementwise_abs(bw[0] - ec[0]) < eh[0] + bound)
                       & (__builtin_elementwise_abs(bw[1] - ec[1]) < eh[1] + bound)
                       & (__builtin_elementwise_abs(bw[2] - ec[2]) < eh[2] + bound))) continue;
        }
        for (int k = k0; k < k1; ++k) {
            wp::vec3 pc = env.prim_bound_center.data[k];
            float reach = bound + env.prim_bound_radius.data[k];
            vf dx = bw[0] - pc[0], dy = bw[1] - pc[1], dz = bw[2] - pc[2];
            vi near = dx * dx + dy * dy + dz * dz < reach * reach;
            if (!lanes(near)) continue;
            // Then its bounding box (a thin board's sphere is wide): most pairs near the sphere stop here.
            const wp::vec3 ph = env.prim_bound_half.data[k];
            near = near & (__builtin_elementwise_abs(dx) < ph[0] + bound) & (__builtin_elementwise_abs(dy) < ph[1] + bound)
                & (__builtin_elementwise_abs(dz) < ph[2] + bound);
            if (!lanes(near)) continue;
            const wp::vec3 xp = env.prim_world_to_local.data[k].p;
            const float* pm = &env.prim_rot.data[k].data[0][0];
            const int kind = env.prim_type.data[k];
            const wp::vec3 size = env.prim_size.data[k];
            vf lx = pm[0] * bw[0] + pm[1] * bw[1] + pm[2] * bw[2] + xp[0];
            vf ly = pm[3] * bw[0] + pm[4] * bw[1] + pm[5] * bw[2] + xp[1];
            vf lz = pm[6] * bw[0] + pm[7] * bw[1] + pm[8] * bw[2] + xp[2];
            near = near & prim_within(kind, size, lx, ly, lz, (vf)bound);
            if (!lanes(near)) continue;
            place_link(l);
            for (int s = start; s < end; ++s) {
                const vf* p = sphere_world[s];
                vf sx = pm[0] * p[0] + pm[1] * p[1] + pm[2] * p[2] + xp[0];
                vf sy = pm[3] * p[0] + pm[4] * p[1] + pm[5] * p[2] + xp[1];
                vf sz = pm[6] * p[0] + pm[7] * p[1] + pm[8] * p[2] + xp[2];
                hit |= lanes(near & prim_within(kind, size, sx, sy, sz, (vf)robot.sphere_radius.data[s]));
                if (stop(hit)) return hit;
            }
        }
    }

    // Self-collision between link pairs (SRDF), link bounding spheres first.
    for (int p = 0; p < robot.self_link_a.shape[0]; ++p) {
        const int a = robot.self_link_a.data[p], b = robot.self_link_b.data[p];
        const float rb = robot.link_bound_radius.data[b];
        const float reach = robot.link_bound_radius.data[a] + rb;
        const vf* ba = bound_world[a];
        const vf* bb = bound_world[b];
        vf dx = ba[0] - bb[0], dy = ba[1] - bb[1], dz = ba[2] - bb[2];
        vi near = dx * dx + dy * dy + dz * dz < reach * reach;
        if (!lanes(near)) continue;
        place_link(a);
        place_link(b);
        for (int s = robot.link_sphere_start.data[a]; s < robot.link_sphere_start.data[a + 1]; ++s) {
            const vf* ps = sphere_world[s];
            const float rs = robot.sphere_radius.data[s];
            vf ex = ps[0] - bb[0], ey = ps[1] - bb[1], ez = ps[2] - bb[2];
            vi close = near & (ex * ex + ey * ey + ez * ez < (rs + rb) * (rs + rb));
            if (!lanes(close)) continue;
            for (int t = robot.link_sphere_start.data[b]; t < robot.link_sphere_start.data[b + 1]; ++t) {
                const vf* pt = sphere_world[t];
                const float touch = rs + robot.sphere_radius.data[t];
                vf fx = ps[0] - pt[0], fy = ps[1] - pt[1], fz = ps[2] - pt[2];
                hit |= lanes(close & (fx * fx + fy * fy + fz * fz < touch * touch));
                if (stop(hit)) return hit;
            }
        }
    }
    return hit;
};
