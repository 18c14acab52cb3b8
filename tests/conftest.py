from __future__ import annotations

import functools
import tempfile
import warnings

import numpy as np
import pytest
from hypothesis import configuration, settings

from smc_pin import Robot, load_robot

# hypothesis keeps its files (example database, caches) in .hypothesis/ of the working
# folder: tests write only into temporary folders
configuration.set_hypothesis_home_dir(tempfile.mkdtemp(prefix="smc_pin-hypothesis-"))
settings.register_profile("smc_pin", database=None)
settings.load_profile("smc_pin")

TEST_ARMS = [
    "su_leung_2link",
    "double_pendulum",
    "ur5",
    "panda",
    "xarm7",
    "double_pendulum_continuous",
]


@functools.cache
def cached_robot(name: str) -> Robot:
    """Load a robot once per test session (tests must not modify it: use .copy())."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_robot(name)


@pytest.fixture(params=TEST_ARMS)
def arm(request: pytest.FixtureRequest) -> Robot:
    return cached_robot(request.param)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
