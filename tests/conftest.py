"""Fixtures shared by the test modules: the robots and a simulated planar3 dataset, built once per session; the
order the modules run in.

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

#: The modules with the longest tests (dataset regenerations, launcher sweeps, servers, command lines), longest first.
#: They run before the rest: pytest-xdist hands out one test at a time (pyproject's ``--dist loadgroup``), so the long
#: tests run side by side from the start and the short ones even out the workers' ends. A module keeps its tests
#: together and in their order (module fixtures are built once per worker); an entry out of date costs time only.
LONGEST_FIRST = (
    "test_shipped_datasets.py",
    "test_survey_security.py",
    "test_launchers.py",
    "test_sweep_report.py",
    "test_solver_agreement.py",
    "test_survey_browser.py",
    "test_survey_server.py",
    "test_recovery.py",
    "test_goals.py",
    "test_quickstart.py",
    "test_faults_runs.py",
    "test_clearance.py",
    "test_start_dependence.py",
    "test_conditional_use.py",
    "test_conditional_metric.py",
    "test_survey_adaptive.py",
    "test_study_sizes.py",
    "test_robots.py",
    "test_projection.py",
    "test_scene_drawing.py",
)


#: The modules whose module-scoped fixtures cost seconds (a training run, a sweep, a built survey, a browser, a
#: subprocess that imports the stack): each runs on one worker (pytest-xdist's ``--dist loadgroup``), so its fixtures
#: are built once, not once on every worker that gets one of its tests. Every other test goes to the first free worker.
ONE_WORKER = (
    "test_frameworks_at_the_edges.py",
    "test_sweep_report.py",
    "test_train_mixture.py",
    "test_survey_browser.py",
    "test_survey_server.py",
    "test_survey_jatos.py",
    "test_survey_files.py",
    "test_queries.py",
    "test_calibration.py",
)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """`LONGEST_FIRST`'s modules first, in its order; every other item after them in the order collected. The
    items of `ONE_WORKER`'s modules grouped by module."""
    rank = {name: k for k, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(LONGEST_FIRST)))
    for item in items:
        if item.path.name in ONE_WORKER:
            item.add_marker(pytest.mark.xdist_group(item.path.stem))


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
