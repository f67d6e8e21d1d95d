// Sine and cosine of 8 lanes (clang vector extensions), for the CPU SIMD check (simd_collide.inc)
// and the robot-specialised forward kinematics (kernels/specialize.py `simd_fk_source`).
auto vsincos = [](vf x, vf& s, vf& c) {
    // Cody-Waite reduction to [-pi/4, pi/4] and Cephes' single-precision polynomials (|err| < 1e-7).
    vf j = __builtin_elementwise_roundeven(x * 0.63661977236758134f);
    vf r = x - j * 1.5703125f;
    r = r - j * 4.837512969970703125e-4f;
    r = r - j * 7.54978995489188216e-8f;
    vf r2 = r * r;
    vf sr = r + r * r2 * (-1.6666654611e-1f + r2 * (8.3321608736e-3f + r2 * (-1.9515295891e-4f)));
    vf cr = 1.0f - 0.5f * r2 + r2 * r2 * (4.166664568298827e-2f + r2 * (-1.388731625493765e-3f + r2 * 2.443315711809948e-5f));
    vi quadrant = __builtin_convertvector(j, vi) & 3;
    vi swap = (quadrant & 1) != 0;
    vf s0 = swap ? cr : sr;
    vf c0 = swap ? sr : cr;
    s = ((quadrant & 2) != 0) ? -s0 : s0;
    c = (((quadrant + 1) & 2) != 0) ? -c0 : c0;
};
