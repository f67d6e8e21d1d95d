"""The kernel modules, CPU SIMD snippets included, compile for CUDA (NVRTC; no GPU needed)."""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest

from firewarp.device import init_warp


@pytest.mark.slow
@pytest.mark.parametrize("name", ["collide", "planners", "planners_lanes", "mining", "shortcut", "primitives", "latent"])
def test_kernel_module_compiles_for_cuda(name, tmp_path):
    wp = init_warp()
    module = importlib.import_module(f"firewarp.kernels.{name}")
    try:
        artifacts = wp.compile_aot_module(module, arch=90, module_dir=str(tmp_path), use_ptx=True)
    except RuntimeError as exc:
        if "NVRTC" in str(exc) or "CUDA" in str(exc):
            pytest.skip(f"no CUDA compiler available: {exc}")
        raise
    assert artifacts and all(Path(p).stat().st_size > 0 for p in artifacts)
