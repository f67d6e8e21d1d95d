"""C++ text shared by the CPU SIMD column scans of the planner and sampler kernels.

Points stored by column (row j of `columns` = coordinate j of every point) let 8 points' squared
distances to a query `q` take one vector operation per dimension. The snippets expect `vf`/`vi`
(8-wide float/int vectors), `col0` (the first column row), `stride`, `dof`, `q` and the block start `i`.
"""

# Squared distances `d` of points i .. i + 7 to the query, and their indices `idx`.
SCAN_DISTANCE = r"""
    vf d = 0.0f;
    for (int j = 0; j < dof; ++j) {
        vf x;
        __builtin_memcpy(&x, col0 + j * stride + i, sizeof(vf));
        vf diff = x - q[j];
        d += diff * diff;
    }
    vi idx = lane + i;
"""
