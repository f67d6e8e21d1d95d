"""The one place that initialises Warp and decides where kernels run."""

from __future__ import annotations

import contextlib
import ctypes
import os
import re
import sys
import tempfile
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

_initialised = False
CUDA_DRIVER_WARNING = "Could not find or load the NVIDIA CUDA driver"
_held_back: list[str] = []  # Warp's init lines kept off stderr (the missing-driver warning)


def init_warp(cuda: bool = False):
    """Import and configure Warp once: no backward pass, quiet, persistent kernel cache.

    Warp's native "could not load the CUDA driver" warning, printed on every CPU-only machine, is
    shown only when the first call says `cuda` (a CUDA device was asked for); else it is held back
    for `resolve_device`'s error.
    """
    global _initialised
    import warp as wp

    if not _initialised:
        os.environ.setdefault("WARP_CACHE_PATH", str(Path.home() / ".cache" / "firewarp" / "warp"))
        wp.config.enable_backward = False
        wp.config.log_level = 30  # warnings and errors only (logging.WARNING)
        wp.config.cache_kernels = True
        _init_filtered(wp, show_cuda_warning=cuda)
        _initialised = True
        if _notice.callback is not None:
            _watch_compiles(wp)
    return wp


def _init_filtered(wp, show_cuda_warning: bool) -> None:
    """wp.init() with what it writes to the stderr descriptor passed on, less the missing-driver
    warning unless `show_cuda_warning` (Warp's C++ prints it; no wp.config setting turns it off)."""
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (AttributeError, OSError, ValueError):  # no stderr descriptor to filter
        wp.init()
        return
    with tempfile.TemporaryFile() as captured:
        os.dup2(captured.fileno(), 2)
        try:
            wp.init()
        finally:
            with contextlib.suppress(AttributeError, OSError, ValueError):
                sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            captured.seek(0)
            passed = []
            for line in captured.read().decode(errors="replace").splitlines(keepends=True):
                if CUDA_DRIVER_WARNING in line and not show_cuda_warning:
                    _held_back.append(line.strip())
                else:
                    passed.append(line)
            if passed:
                os.write(2, "".join(passed).encode())


def resolve_device(name: str | None = None) -> str:
    """`None`/"auto" -> CUDA when present, else CPU; "cpu", "cuda", "cuda:N" as given. Other names
    raise ValueError; a CUDA device Warp cannot see raises RuntimeError."""
    if name not in (None, "auto", "cpu", "cuda") and re.fullmatch(r"cuda:\d+", str(name)) is None:
        raise ValueError(f"unknown device {name!r}: use cpu, cuda or cuda:N")
    wp = init_warp(cuda=name not in (None, "auto", "cpu"))
    if name in (None, "auto"):
        return "cuda:0" if wp.is_cuda_available() else "cpu"
    if name.startswith("cuda"):
        count = wp.get_cuda_device_count() if wp.is_cuda_available() else 0
        index = 0 if name == "cuda" else int(name.split(":")[1])
        if index >= count:
            raise RuntimeError(f"device {name!r} requested but Warp found "
                               + (f"{count} CUDA device(s)" if count else "no CUDA device")
                               + "".join(f" ({line})" for line in _held_back))
    return "cuda:0" if name == "cuda" else name


# ---------------------------------------------------------------------------------- compile notice
class _Notice:
    callback: Callable[[], None] | None = None  # called before the first build of a kernel module
    watching = False  # Module.load wrapped


_notice = _Notice()


@contextlib.contextmanager
def compile_notice(callback: Callable[[], None]) -> Iterator[None]:
    """Within the block, call `callback()` once, just before Warp builds the first firewarp kernel
    module its kernel cache lacks (a first run compiles for seconds with nothing else to show)."""
    previous, _notice.callback = _notice.callback, callback
    try:
        if _initialised:
            _watch_compiles(init_warp())
        yield
    finally:
        _notice.callback = previous


def _watch_compiles(wp) -> None:
    """Wrap Warp's Module.load (Warp has no hook before a build) to call the pending notice before
    a firewarp module that is neither loaded nor in the kernel cache is loaded."""
    if _notice.watching:
        return
    original = wp.Module.load

    def load(module, device, block_dim=None, *args, **kwargs):
        callback = _notice.callback
        if callback is not None and module.name.startswith("firewarp.") and not _built(wp, module, device, block_dim):
            _notice.callback = None  # once
            callback()
        return original(module, device, block_dim, *args, **kwargs)

    load.__doc__, load.__wrapped__ = original.__doc__, original
    wp.Module.load = load
    _notice.watching = True


def _built(wp, module, device, block_dim) -> bool:
    """Whether `module` is loaded on `device` or its binary is in Warp's kernel cache (True where
    Warp's internals differ from what this reads: no notice rather than a wrong one)."""
    try:
        device = wp.get_device(device)
        block_dim = module.options["block_dim"] if block_dim is None else block_dim
        if module.execs.get((device.context, block_dim)) is not None:
            return True
        name = module.get_module_identifier(block_dim=block_dim)
        binary = module._get_compile_output_name(device, block_dim=block_dim)
        return os.path.isfile(os.path.join(wp.config.kernel_cache_dir, name, binary))
    except Exception:
        return True


class RecordedLaunch:
    """A recorded kernel launch and its preallocated input/output arrays (host views on the CPU).

    On the CPU the kernel is called through its compiled entry point with arguments packed once:
    Warp re-packs every argument of a recorded launch on each `launch()` (~100 µs for the robot and
    scene tables), which would dominate small queries.
    """

    def __init__(self, launch, io: dict | None = None, capacity: int = 0, device: str = "cpu", dim: int = 1):
        io = io or {}
        self.launch_cmd, self.io, self.capacity, self.device = launch, io, capacity, device
        self.views = {k: a.numpy() for k, a in io.items()} if device == "cpu" else None
        self.dim = dim
        self._args, self._fields, self._values = None, {}, {}  # the packed struct; name -> index; last set
        self._numbers = {}  # name -> int or float: the struct's plain number fields (with `_direct` only)
        self._vectors = {}  # name -> the Warp vector / matrix type of the struct's field (with `_direct` only)
        self._direct = self._bind_cpu_entry() if self.views is not None else None

    def _bind_cpu_entry(self):
        """A callable running the kernel with the arguments packed now; None where Warp's internals
        differ from what this expects (other versions), so that `launch_cmd.launch()` is used."""
        import ctypes

        cmd = self.launch_cmd
        try:
            if cmd.block_dim > 1 or cmd.adjoint:
                return None
            cmd.launch()  # fills Warp's argument-struct cache for these parameter types
            struct_type, fields = cmd.kernel._invoke_cache[(tuple(type(p) for p in cmd.params[1:]), False)]
            args = struct_type()
            for i, field in enumerate(fields):
                setattr(args, field[0], cmd.params[1 + i])
            forward, packed = cmd.hooks.forward, ctypes.byref(args)
        except (AttributeError, KeyError, TypeError, ValueError):
            return None
        self._args = args  # (`set` repacks a field; the struct holds copies of the array descriptors)
        self._fields = {arg.label: (i, fields[i][0]) for i, arg in enumerate(cmd.kernel.adj.args)}
        # Plain number fields: `set` writes them into the struct itself (0.1 µs; Warp's repacking: ~2-3 µs each).
        self._numbers = {arg.label: _CTYPE_NUMBERS[fields[i][1]] for i, arg in enumerate(cmd.kernel.adj.args)
                         if fields[i][1] in _CTYPE_NUMBERS}
        # Warp vectors and matrices (ctypes arrays): a value of the field's own type is copied in (~0.3 µs).
        self._vectors = {arg.label: fields[i][1] for i, arg in enumerate(cmd.kernel.adj.args)
                         if isinstance(fields[i][1], type) and issubclass(fields[i][1], ctypes.Array)}

        def call():
            forward(ctypes.byref(cmd.params[0]), packed)  # params[0]: the launch bounds (set_dim)

        return call

    def set(self, **values) -> None:
        """Kernel parameters by name; one equal to the value last set here (an array: the same object)
        is skipped, so a query pays for what changed alone."""
        cmd, kept, numbers, vectors = self.launch_cmd, self._values, self._numbers, self._vectors
        for name, value in values.items():
            number = numbers.get(name)
            if number is not None and isinstance(value, (int, np.integer) if number is int else (int, float, np.number)):
                setattr(self._args, self._fields[name][1], number(value))  # (`_direct` reads the struct alone;
                continue  # writing a number costs less than comparing it)
            if type(value) is vectors.get(name):  # (as a number: writing it costs less than comparing)
                setattr(self._args, self._fields[name][1], value)
                kept[name] = value
                continue
            old = kept.get(name, _UNSET)
            if old is value or (old is not _UNSET and _same(old, value)):
                continue
            cmd.set_param_by_name(name, value)
            self._values[name] = value
            if self._args is not None:
                i, field = self._fields[name]
                setattr(self._args, field, cmd.params[1 + i])

    def resize(self, batch: int) -> None:
        if batch != self.dim:
            self.launch_cmd.set_dim(batch)
            self.dim = batch

    def put(self, key: str, values: np.ndarray) -> None:
        if self.views is not None:
            self.views[key][: len(values)] = values  # zero-copy view of host memory
        else:
            import warp as wp

            arr = self.io[key]
            wp.copy(arr, wp.array(values, dtype=arr.dtype, device=self.device), count=int(np.size(values)))

    def launch(self) -> None:
        if self._direct is not None:
            self._direct()
        else:
            self.launch_cmd.launch()

    def get(self, key: str, n: int) -> np.ndarray:
        if self.views is not None:
            return self.views[key][:n]
        return self.io[key].numpy()[:n]

    def item(self, key: str, i: int = 0):
        """Element i of output `key` as a Python number (on the CPU from its host view: a numpy call on a small
        array costs ~10 us with the caches a search leaves)."""
        if self.views is not None:
            return self.views[key].item(i)
        return self.io[key].numpy()[i].item()


_UNSET = object()  # RecordedLaunch.set: a parameter not set there yet
# ctypes field types of Warp's packed scalar kernel arguments -> the Python type a field takes.
_CTYPE_NUMBERS = {t: int for t in (ctypes.c_int8, ctypes.c_int16, ctypes.c_int32, ctypes.c_int64, ctypes.c_uint8,
                                   ctypes.c_uint16, ctypes.c_uint32, ctypes.c_uint64)} | \
                 {t: float for t in (ctypes.c_float, ctypes.c_double)}


def _same(a, b) -> bool:
    """The same array object, or equal plain values (numbers, Warp vectors) of one type."""
    if a is b:
        return True
    if type(a) is not type(b):
        return False
    if isinstance(a, ctypes.Array):  # Warp vectors and matrices: their bytes (iterating one, or its swizzle
        return bytes(a) == bytes(b)  # lookup of a missing attribute, costs ~10 µs)
    if hasattr(a, "ptr"):
        return False
    try:
        return tuple(a) == tuple(b) if hasattr(a, "__len__") else bool(a == b)
    except TypeError:
        return False
