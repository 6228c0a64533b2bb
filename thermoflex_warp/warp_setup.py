"""Warp initialisation and device selection shared by the package.

On a machine without the NVIDIA driver, Warp's native ``wp_init`` prints "Warp CUDA warning:
Could not find or load the NVIDIA CUDA driver. GPU execution will not be available." to the
process's stderr (C ``fprintf``, so neither ``warp.config.quiet`` nor Python's warnings filter
it).  Unless a CUDA device is asked for, :func:`init` runs ``wp.init()`` with file descriptor 2
sent to a temporary file and writes back everything but that one line, so real errors still
show.  A CUDA device asked for where there is none is refused by :func:`resolve_device` with its
own message.  ``THERMOFLEX_WARP_VERBOSE=1`` shows Warp's output unfiltered.
"""
import os
import sys
import tempfile

import warp as wp

wp.config.quiet = True
wp.config.log_level = 30
_initialised = False
#: the one line of Warp's native initialisation that init() leaves out unless CUDA was asked for
DRIVER_WARNING = "Could not find or load the NVIDIA CUDA driver"


def _init_without_driver_warning():
    """wp.init() with fd 2 captured; every captured line but DRIVER_WARNING's goes back to fd 2."""
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):
        wp.init()
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            wp.init()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            lines = tmp.read().decode("utf-8", "replace").splitlines(keepends=True)
            kept = "".join(line for line in lines if DRIVER_WARNING not in line)
            if kept:
                os.write(2, kept.encode("utf-8", "replace"))


def init(cuda_requested=False):
    """Initialise Warp once; the missing-driver line is shown only if ``cuda_requested``."""
    global _initialised
    if not _initialised:
        if cuda_requested or os.environ.get("THERMOFLEX_WARP_VERBOSE", "") not in ("", "0"):
            wp.init()
        else:
            _init_without_driver_warning()
        _initialised = True


def resolve_device(device=None) -> str:
    """Normalise a device name ("cpu", "cuda", "cuda:N"); raise ValueError if unavailable."""
    name = "cpu" if device in (None, "") else str(device)
    init(cuda_requested=name.startswith("cuda"))
    if name == "cuda":
        name = "cuda:0"
    if name != "cpu" and not name.startswith("cuda:"):
        raise ValueError(f"device = {name!r}: allowed 'cpu', 'cuda' or 'cuda:N'")
    if name.startswith("cuda") and not wp.is_cuda_available():
        raise ValueError(f"device = {name!r}: no CUDA device is available on this machine (use 'cpu')")
    try:
        wp.get_device(name)
    except Exception as exc:  # warp raises RuntimeError/ValueError for unknown ordinals
        raise ValueError(f"device = {name!r}: {exc}") from None
    return name


def available_devices():
    """Names of the Warp devices usable here, CPU first."""
    init()
    names = ["cpu"]
    if wp.is_cuda_available():
        names += [f"cuda:{i}" for i in range(wp.get_cuda_device_count())]
    return names


def host_copy(a: "wp.array"):
    """A host NumPy array of the device array a's values that no later write to a changes: on a CUDA
    device the download itself (a fresh host buffer each call), on the CPU device a copy (there
    ``a.numpy()`` is a view of a's memory).  At 1e6 entries the extra copy of a download cost ~1 ms a
    vector on the GPU machines' hosts, ~60 ms a full-model step (2026-12-22)."""
    h = a.numpy()
    return h if a.device.is_cuda else h.copy()
