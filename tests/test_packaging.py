"""The wheel ships every package, the Hydra configs and the shipped datasets (built from a copy of the sources)."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
# what a clone holds besides the sources: virtual environments, build outputs, run directories
NOT_SOURCES = (
    ".git",
    ".venv*",
    "build",
    "dist",
    "*.egg-info",
    "__pycache__",
    ".pytest_cache",
    "outputs",
    "multirun",
    "lightning_logs",
)


def _files(folder: Path, pattern: str) -> set[str]:
    return {
        p.relative_to(folder).as_posix() for p in folder.rglob(pattern) if p.is_file() and "__pycache__" not in p.parts
    }


def test_wheel_holds_every_module_the_configs_and_the_datasets(tmp_path):
    source = tmp_path / "source"
    shutil.copytree(REPO, source, ignore=shutil.ignore_patterns(*NOT_SOURCES))  # no stale build/ of the checkout
    result = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path / "dist"), str(source)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    [wheel] = (tmp_path / "dist").glob("metriclearn-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())

    modules = {f"metriclearn/{name}" for name in _files(REPO / "metriclearn", "*.py")}
    urdfs = {f"metriclearn/{name}" for name in _files(REPO / "metriclearn", "*.urdf")}
    # the survey's page: the vendored jsPsych build, its license and versions, the survey's script and style
    survey_static = {
        f"metriclearn/survey/static/{name}" for name in _files(REPO / "metriclearn" / "survey" / "static", "*")
    }
    assert {
        "metriclearn/survey/static/jspsych/jspsych.js",
        "metriclearn/survey/static/jspsych/LICENSE.md",
        "metriclearn/survey/static/metriclearn/survey.js",
    } <= survey_static
    meshes = {f"metriclearn/robots/meshes/{name}" for name in _files(REPO / "metriclearn" / "robots" / "meshes", "*")}
    assert {"metriclearn/robots/meshes/jaco7/base.stl", "metriclearn/robots/meshes/jaco7/SOURCE.json"} <= meshes
    proxies = {
        f"metriclearn/robots/proxies/{name}" for name in _files(REPO / "metriclearn" / "robots" / "proxies", "*")
    }
    assert "metriclearn/robots/proxies/jaco7_closed.json" in proxies
    configs = {f"metriclearn/conf/{name}" for name in _files(REPO / "conf", "*") if name.endswith((".yaml", ".py"))}
    datasets = {f"metriclearn/datasets/{name}" for name in _files(REPO / "datasets", "*")}
    assert {
        "metriclearn/conf/config.yaml",
        "metriclearn/conf/model/default.yaml",
        "metriclearn/datasets/planar3_sim/responses.csv",
        "metriclearn/datasets/jaco7_sim/metadata.yaml",
    } <= configs | datasets
    assert modules | urdfs | meshes | proxies | survey_static | configs | datasets == {
        n for n in names if not n.startswith("metriclearn-")
    }
    entry_points = next(n for n in names if n.endswith(".dist-info/entry_points.txt"))
    assert "metriclearn-train = metriclearn.cli.train:main" in zipfile.ZipFile(wheel).read(entry_points).decode()
    assert (
        "metriclearn-survey = metriclearn.survey.command_line:main"
        in zipfile.ZipFile(wheel).read(entry_points).decode()
    )
