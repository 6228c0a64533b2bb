"""host_memory.keep_freed_memory: glibc's malloc serves the large NumPy temporaries from the heap.

Reference: glibc's malloc statistics (mallinfo2, malloc.h): ``hblkhd`` counts the bytes held in
mmap'ed blocks.  Once the thresholds are set, an 8 MB array (a free-dof vector at 1e6 dofs) adds
nothing there (it comes from the heap).  The test takes 40 MB: glibc's default (mmap above 128 kB, the
threshold raised by its dynamic rule at most to 32 MB) always maps a block that large, so a setting
that did not take would fail it (checked: without the setting the 40 MB are mmap'ed)."""
import ctypes

import numpy as np
import pytest

from thermoflex_warp import host_memory


class _MallInfo2(ctypes.Structure):
    _fields_ = [(name, ctypes.c_size_t) for name in
                ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks", "uordblks", "fordblks",
                 "keepcost")]


def _mmapped_bytes():
    try:
        f = ctypes.CDLL("libc.so.6").mallinfo2
    except (OSError, AttributeError):
        pytest.skip("no glibc mallinfo2 here")
    f.restype = _MallInfo2
    return f().hblkhd


def test_large_temporaries_come_from_the_heap(monkeypatch):
    monkeypatch.setattr(host_memory, "_state", None)
    if not host_memory.keep_freed_memory():
        pytest.skip("not glibc")
    assert host_memory.keep_freed_memory() is True                 # idempotent
    before = _mmapped_bytes()
    x = np.ones(5_000_000)           # 40 MB: above glibc's 32 MB ceiling of its dynamic threshold, so
    assert _mmapped_bytes() - before < x.nbytes       # default malloc would always mmap it
    del x


def test_opt_out_by_environment(monkeypatch):
    monkeypatch.setattr(host_memory, "_state", None)
    monkeypatch.setenv("THERMOFLEX_MALLOC", "default")
    assert host_memory.keep_freed_memory() is False
    monkeypatch.setattr(host_memory, "_state", None)


def test_host_copy_is_not_changed_by_a_later_device_write(device):
    """warp_setup.host_copy: the values at the call, in a host array that a later write to the device
    array leaves alone (on the CPU device ``numpy()`` is a view, so it copies; on CUDA the download is
    already its own buffer)."""
    import warp as wp
    from thermoflex_warp.warp_setup import host_copy
    a = wp.array(np.arange(6.0), dtype=wp.float64, device=device)
    h = host_copy(a)
    a.fill_(-1.0)
    assert np.array_equal(h, np.arange(6.0)) and np.all(a.numpy() == -1.0)
    if wp.get_device(device).is_cpu:          # the case the copy is for: the view would have changed
        assert np.all(a.numpy() == -1.0) and np.shares_memory(a.numpy(), a.numpy())
