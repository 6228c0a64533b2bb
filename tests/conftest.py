"""Shared fixtures: every device test runs on each available Warp device (CUDA skipped without a GPU).

Hypothesis profiles (issue 14 item 1): "ci" is derandomized (the same examples on every run, no
example database), so that a property test never finds a new bug first in CI; "dev" draws random
examples (and keeps failing ones in the local database).  The profile is HYPOTHESIS_PROFILE if set,
else "ci" where the CI environment variable is set, else "dev".
"""
import os

import pytest

from thermoflex_warp.warp_setup import available_devices

try:                       # a machine without hypothesis (the GPU machine) still runs the device tests
    from hypothesis import settings
except ImportError:        # pragma: no cover
    settings = None
if settings is not None:
    settings.register_profile("ci", derandomize=True, database=None, deadline=None, print_blob=True)
    settings.register_profile("dev", deadline=None, print_blob=True)
    HYPOTHESIS_PROFILE = os.environ.get("HYPOTHESIS_PROFILE") or ("ci" if os.environ.get("CI") else "dev")
    settings.load_profile(HYPOTHESIS_PROFILE)

DEVICES = available_devices()
HAS_CUDA = any(d.startswith("cuda") for d in DEVICES)
requires_cuda = pytest.mark.skipif(not HAS_CUDA, reason="no CUDA device")

DEVICE_PARAMS = ["cpu", pytest.param("cuda:0", marks=requires_cuda)]


@pytest.fixture(params=DEVICE_PARAMS)
def device(request):
    return request.param
