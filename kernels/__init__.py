"""Pure Warp kernels and functions (installed as `firewarp.kernels`).

Arguments are grouped as model / inputs / outputs, inputs named `*_in` and outputs `*_out`.
"""
