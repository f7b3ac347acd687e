"""Fixtures shared by the test modules: the robots, built once per session."""

import pytest

from metriclearn import robots


@pytest.fixture(scope="session")
def planar3():
    return robots.load("planar3")


@pytest.fixture(scope="session")
def jaco7():
    return robots.load("jaco7")
