"""Fixtures shared by the test modules: the robots and a simulated planar3 dataset, built once per session.

The suite runs one torch thread per process: pytest-xdist already starts one worker per core, and
the command lines the tests start inherit the setting. More intra-op threads than idle cores make
OpenMP's workers wait for each other at every small operation (`metriclearn.projection.threads`).
"""

import os

# before torch is imported, here and in every subprocess the tests start
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

from pathlib import Path  # noqa: E402

import pytest  # noqa: E402
import torch  # noqa: E402

from metriclearn import robots  # noqa: E402

torch.set_num_threads(int(os.environ["OMP_NUM_THREADS"]))

from simulated_datasets import write_planar3_dataset  # noqa: E402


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
