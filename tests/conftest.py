"""Fixtures shared by the test modules: the robots and a simulated planar3 dataset, built once per session."""

from pathlib import Path

import pytest

from metriclearn import robots

from simulated_datasets import write_planar3_dataset


@pytest.fixture(scope="session")
def planar3():
    return robots.load("planar3")


@pytest.fixture(scope="session")
def jaco7():
    return robots.load("jaco7")


@pytest.fixture(scope="session")
def planar3_dataset(tmp_path_factory) -> Path:
    """A simulated planar3 dataset folder (18 questions per task, criteria naturalness and closeness)."""
    path = tmp_path_factory.mktemp("data") / "planar3_fixture"
    write_planar3_dataset(path)
    return path
