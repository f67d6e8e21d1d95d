"""Generated Warp modules: written once under Warp's kernel cache, imported, kept per process.

Robot-specialised code (`kernels/specialize.py`) is Python source that Warp compiles like any
module; its file sits beside Warp's binaries (`WARP_CACHE_PATH`, see `device.init_warp`), named by
the hash of what it was generated from, and is rewritten only when missing or different.
"""

from __future__ import annotations

import importlib.util
import os
import sys
import tempfile
import threading
from pathlib import Path
from types import ModuleType

from .device import init_warp

_lock = threading.Lock()
_modules: dict[str, ModuleType] = {}


def source_dir() -> Path:
    """Where generated modules are written: beside Warp's kernel binaries."""
    wp = init_warp()
    return Path(wp.config.kernel_cache_dir) / "firewarp_specialized"


def import_generated(stem: str, make_source) -> ModuleType:
    """The module `firewarp.kernels.<stem>`, from `make_source()` on first use in this process (the
    stem names what the source was generated from, so one stem always has one source)."""
    with _lock:
        module = _modules.get(stem)
        if module is not None:
            return module
        path = source_dir() / f"{stem}.py"
        source = make_source()
        if not path.is_file() or path.read_text() != source:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.stem, suffix=".tmp")
            with os.fdopen(fd, "w") as f:
                f.write(source)
            os.chmod(tmp, 0o644)
            os.replace(tmp, path)  # whole or not at all: another process may import it meanwhile
        name = f"firewarp.kernels.{stem}"
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
        _modules[stem] = module
        return module
