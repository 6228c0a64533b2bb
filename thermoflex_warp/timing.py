"""Opt-in wall-clock accounting of the hot paths (heating, assembly, solve), for ``thermoflex bench``.

Off by default (one attribute test per call); ``enable()`` turns it on and synchronises the
Warp device at the end of each timed block, so asynchronous CUDA launches are charged to the
block that issued them.
"""
import time
from collections import defaultdict
from contextlib import contextmanager

TIMERS = defaultdict(float)
_state = {"on": False, "device": None}


def enable(device=None):
    _state["on"], _state["device"] = True, device
    TIMERS.clear()


def disable():
    _state["on"] = False


@contextmanager
def timed(name):
    if not _state["on"]:
        yield
        return
    t0 = time.perf_counter()
    try:
        yield
    finally:
        if _state["device"] and str(_state["device"]).startswith("cuda"):
            import warp as wp
            wp.synchronize_device(_state["device"])
        TIMERS[name] += time.perf_counter() - t0
