"""scripts/summarize_sweep.py on hand-written metrics.json files: layout, order, CSV, conflicts."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pandas as pd
import pytest

from metriclearn.errors import MetricLearnError

_SPEC = importlib.util.spec_from_file_location("summarize_sweep", Path(__file__).resolve().parents[1] / "scripts" / "summarize_sweep.py")
summarize = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(summarize)


def _write(root: Path, name: str, **fields) -> None:
    record = {"robot": "planar3", "criterion": "naturalness", "task": "contraction", "metric": "full",
              "normalization": "frobenius", "metric_options": {"lkj_eta": None}, "kl_euclidean": 8.5,
              "kl_learned": 2.0, "n_questions": 18, **fields}
    (root / name).mkdir(parents=True)
    (root / name / "metrics.json").write_text(json.dumps(record))
    (root / name / "events.out.tfevents.x").write_text("not read")


def test_tables_follow_the_papers_layout_per_robot(tmp_path, capsys):
    _write(tmp_path, "0", criterion="closeness", task="expansion", metric="diagonal", kl_euclidean=2.7, kl_learned=1.9)
    _write(tmp_path, "1", criterion="naturalness", task="expansion", kl_euclidean=3.8, kl_learned=1.9)
    _write(tmp_path, "2", kl_learned=2.1)
    _write(tmp_path, "3", metric="diagonal", kl_learned=3.0)
    _write(tmp_path, "4", normalization="free", kl_learned=1.5)
    _write(tmp_path, "5", robot="jaco7", metric="diagonal", metric_options={}, kl_euclidean=5.1, kl_learned=3.5)
    tables = summarize.main([str(tmp_path), "--out", str(tmp_path / "out")])
    planar = tables["planar3"]
    assert list(planar.index) == [("naturalness", "contraction"), ("naturalness", "expansion"), ("closeness", "expansion")]
    assert list(planar.columns) == ["questions", "Euclidean", "diagonal", "full", "full (free)"]
    assert planar.loc[("naturalness", "contraction")].tolist() == [18, 8.5, 3.0, 2.1, 1.5]
    assert pd.isna(planar.loc[("closeness", "expansion"), "full"])
    printed = capsys.readouterr().out
    assert "| closeness | expansion | 18 | 2.7000 | 1.9000 | n/a | n/a |" in printed
    assert tables["jaco7"].loc[("naturalness", "contraction"), "diagonal"] == 3.5
    csv = pd.read_csv(tmp_path / "out" / "kl_table_planar3.csv", index_col=[0, 1])
    assert csv.loc[("naturalness", "contraction"), "full"] == 2.1


def test_conflicting_runs_are_errors(tmp_path):
    _write(tmp_path / "dup", "a")
    _write(tmp_path / "dup", "b")
    with pytest.raises(MetricLearnError, match=r"all fit full to planar3 naturalness contraction"):
        summarize.kl_tables(summarize.load_records(tmp_path / "dup"))
    _write(tmp_path / "split", "a")
    _write(tmp_path / "split", "b", metric="diagonal", kl_euclidean=7.0)
    with pytest.raises(MetricLearnError, match="disagree on the Euclidean KL"):
        summarize.kl_tables(summarize.load_records(tmp_path / "split"))
    (tmp_path / "empty").mkdir()
    with pytest.raises(MetricLearnError, match="no metrics.json"):
        summarize.load_records(tmp_path / "empty")
    with pytest.raises(MetricLearnError, match="does not exist"):
        summarize.load_records(tmp_path / "missing")
