"""`device.RecordedLaunch`: a recorded CPU launch called through its packed entry point, its parameters set
by name (only those that changed), and Warp's own launch where that entry point is not used."""

import numpy as np
import pytest

from firewarp.device import RecordedLaunch, init_warp

wp = init_warp()


@wp.kernel
def fill_kernel(value: float, count: int, out: wp.array(dtype=float)):
    i = wp.tid()
    if i < count:
        out[i] = value


@pytest.mark.parametrize("direct", [True, False], ids=["packed-entry", "warp-launch"])
def test_recorded_launch_sets_what_changed(direct, monkeypatch):
    if not direct:
        monkeypatch.setattr(RecordedLaunch, "_bind_cpu_entry", lambda self: None)
    a, b = (wp.zeros(8, dtype=float, device="cpu") for _ in range(2))
    run = RecordedLaunch(wp.launch(fill_kernel, dim=8, inputs=[0.0, 0, a], device="cpu", record_cmd=True), dim=8)
    assert (run._direct is not None) == direct
    calls = []
    original = run.launch_cmd.set_param_by_name
    monkeypatch.setattr(run.launch_cmd, "set_param_by_name", lambda name, value: (calls.append(name),
                                                                                  original(name, value)))
    run.set(value=2.0, count=3, out=a)
    run.launch()
    np.testing.assert_array_equal(a.numpy(), [2, 2, 2, 0, 0, 0, 0, 0])
    calls.clear()
    run.set(value=2.0, count=5, out=b)  # the value unchanged: not set again
    run.launch()
    # With the packed entry point numbers are written into its argument struct, not through Warp.
    assert sorted(calls) == (["out"] if direct else ["count", "out"])
    np.testing.assert_array_equal(b.numpy(), [2] * 5 + [0] * 3)
    np.testing.assert_array_equal(a.numpy(), [2, 2, 2, 0, 0, 0, 0, 0])  # the first array no longer written
    calls.clear()
    run.set(value=-1.0, count=5, out=b)
    run.resize(4)  # four threads: the fifth element keeps its value
    run.launch()
    assert calls == ([] if direct else ["value"])
    np.testing.assert_array_equal(b.numpy(), [-1] * 4 + [2] + [0] * 3)


def test_recorded_launch_numbers_keep_their_kind():
    """A float into an integer parameter goes through Warp (which refuses it), never truncated by the struct."""
    a = wp.zeros(8, dtype=float, device="cpu")
    run = RecordedLaunch(wp.launch(fill_kernel, dim=8, inputs=[0.0, 0, a], device="cpu", record_cmd=True), dim=8)
    run.set(value=np.float32(1.5), count=np.int64(2))  # numpy scalars take the fast path too
    run.launch()
    np.testing.assert_array_equal(a.numpy(), [1.5, 1.5] + [0] * 6)
    with pytest.raises((TypeError, ValueError, RuntimeError)):
        run.set(count=2.7)


def test_equal_values_are_recognised_as_unchanged():
    """`_same`: equal Warp vectors and numbers of one type, the same array object; nothing else."""
    from firewarp.device import _same

    assert _same(wp.vec3i(1, 2, 3), wp.vec3i(1, 2, 3)) and not _same(wp.vec3i(1, 2, 3), wp.vec3i(1, 2, 4))
    assert not _same(wp.vec3i(1, 2, 3), wp.vec3d(1.0, 2.0, 3.0)) and _same(2.5, 2.5) and not _same(2, 2.0)
    a = wp.zeros(3, dtype=float, device="cpu")
    assert _same(a, a) and not _same(a, wp.zeros(3, dtype=float, device="cpu"))


@wp.kernel
def offset_kernel(shift: wp.vec3i, out: wp.array(dtype=wp.vec3i)):
    out[wp.tid()] = shift + wp.vec3i(wp.tid(), 0, 0)


@pytest.mark.parametrize("direct", [True, False], ids=["packed-entry", "warp-launch"])
def test_recorded_launch_vectors_are_written_through(direct, monkeypatch):
    """A Warp vector of the parameter's own type is copied into the packed struct (not through Warp); a value
    of another kind (a tuple) still goes through Warp, and setting back an earlier value is not skipped."""
    if not direct:
        monkeypatch.setattr(RecordedLaunch, "_bind_cpu_entry", lambda self: None)
    out = wp.zeros(2, dtype=wp.vec3i, device="cpu")
    run = RecordedLaunch(wp.launch(offset_kernel, dim=2, inputs=[wp.vec3i(0, 0, 0), out], device="cpu",
                                   record_cmd=True), dim=2)
    calls = []
    original = run.launch_cmd.set_param_by_name
    monkeypatch.setattr(run.launch_cmd, "set_param_by_name", lambda name, value: (calls.append(name),
                                                                                  original(name, value)))
    first, second = wp.vec3i(1, 2, 3), wp.vec3i(7, 8, 9)
    for shift in (first, second, first, (4, 5, 6)):
        run.set(shift=shift)
        run.launch()
        np.testing.assert_array_equal(out.numpy(), [[shift[0] + i, shift[1], shift[2]] for i in range(2)])
    assert calls == (["shift"] if direct else ["shift"] * 4)
