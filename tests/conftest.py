"""Shared fixtures: every device test runs on each available Warp device (CUDA skipped without a GPU)."""
import pytest

from thermoflex_warp.warp_setup import available_devices

DEVICES = available_devices()
HAS_CUDA = any(d.startswith("cuda") for d in DEVICES)
requires_cuda = pytest.mark.skipif(not HAS_CUDA, reason="no CUDA device")

DEVICE_PARAMS = ["cpu", pytest.param("cuda:0", marks=requires_cuda)]


@pytest.fixture(params=DEVICE_PARAMS)
def device(request):
    return request.param
