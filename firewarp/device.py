"""The one place that initialises Warp and decides where kernels run."""

from __future__ import annotations

import os
from pathlib import Path

_initialised = False


def init_warp():
    """Import and configure Warp once: no backward pass, quiet, persistent kernel cache."""
    global _initialised
    import warp as wp

    if not _initialised:
        os.environ.setdefault("WARP_CACHE_PATH", str(Path.home() / ".cache" / "firewarp" / "warp"))
        wp.config.enable_backward = False
        wp.config.log_level = 30  # warnings and errors only (logging.WARNING)
        wp.config.cache_kernels = True
        wp.init()
        _initialised = True
    return wp


def resolve_device(name: str | None = None) -> str:
    """`None`/"auto" -> CUDA when present, else CPU; "cpu", "cuda", "cuda:N" as given."""
    wp = init_warp()
    if name in (None, "auto"):
        return "cuda:0" if wp.is_cuda_available() else "cpu"
    if name.startswith("cuda") and not wp.is_cuda_available():
        raise RuntimeError(f"device {name!r} requested but Warp found no CUDA device")
    return "cuda:0" if name == "cuda" else name
