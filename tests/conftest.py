from __future__ import annotations

import functools
import warnings

import numpy as np
import pytest

from smc_pin import Robot, load_robot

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
