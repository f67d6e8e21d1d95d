"""C++ text shared by the CPU SIMD column scans of the planner and sampler kernels.

Points stored by column (rows column_row .. column_row + dof - 1 of `columns`: one coordinate of every
point each) let 8 points' squared distances to a query take one vector operation per dimension. A
scan's native function takes `columns`, `column_row`, `work`, `target_row` (the query's row of
`work`) and `dof`; its body loops over blocks starting at `i` and uses `{distance}`.
"""

from .collide import CUDA_GUARD, SIMD_MAX_DOF

_HEAD = f"const int SIMD_MAX_DOF = {SIMD_MAX_DOF};\n" + r"""
typedef float vf __attribute__((ext_vector_type(8)));
typedef int vi __attribute__((ext_vector_type(8)));
const int stride = (int)(columns.strides[0] / sizeof(float));
const float* col0 = &wp::index(columns, column_row, 0);
float q[SIMD_MAX_DOF];
for (int j = 0; j < dof; ++j) q[j] = wp::index(work, target_row, j);
const vi lane = {0, 1, 2, 3, 4, 5, 6, 7};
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


def column_scan(cuda_return: str, body: str) -> str:
    """A scan snippet for the CPU; CUDA modules compile it too but never call it (their simd flags are 0)."""
    return CUDA_GUARD.format(cuda=f"return {cuda_return};", cpu=_HEAD + body.replace("{distance}", SCAN_DISTANCE))
