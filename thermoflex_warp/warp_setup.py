"""Warp initialisation and device selection shared by the package."""
import warp as wp

wp.config.quiet = True
wp.config.log_level = 30
_initialised = False


def init():
    global _initialised
    if not _initialised:
        wp.init()
        _initialised = True


def resolve_device(device=None) -> str:
    """Normalise a device name ("cpu", "cuda", "cuda:N"); raise ValueError if unavailable."""
    init()
    name = "cpu" if device in (None, "") else str(device)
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
