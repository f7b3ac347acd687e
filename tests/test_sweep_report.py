"""metriclearn.reports.sweep_report and scripts/report.py on real sweeps: every table, the paper's numbers,
self-contained HTML, intervals, errors."""

from __future__ import annotations

import base64
import json
import shutil
import subprocess
import sys
from collections.abc import Callable
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from metriclearn.analysis.effect_tables import effect_settings, write_effect_tables
from metriclearn.cli.evaluate import main as evaluate
from metriclearn.cli.train import main as train
from metriclearn.errors import command_line_errors
from metriclearn.reports.kl_intervals import NORMAL_95, sweep_bars
from metriclearn.reports.sweep_report import write_report
from metriclearn.reports.sweep_summary import load_jobs
from metriclearn.simulation.paper_tables import PAPER_KL

from checks import hydra_in_process, job_folder

REPO = Path(__file__).resolve().parents[1]
DATASET = REPO / "datasets" / "planar3_sim"


def _hydra(main: Callable[[], None], *overrides: str, multirun: bool = False) -> None:
    """The command line's run (or sweep, `multirun`) of `main` on the shipped planar3 data, in-process."""
    hydra_in_process(main, *(["-m"] if multirun else []), f"dataset.path={DATASET}", "logger=none", *overrides)


@pytest.fixture(scope="module")
def sweeps(tmp_path_factory) -> dict[str, Path]:
    """A training sweep (diagonal, full x contraction, expansion) with a bootstrap job inside, and a cv sweep."""
    root = tmp_path_factory.mktemp("sweeps")
    _hydra(
        train,
        "metric=diagonal,full",
        "criterion=closeness",
        "task=contraction,expansion",
        "trainer.enable_progress_bar=false",
        f"hydra.sweep.dir={root / 'train'}",
        multirun=True,
    )
    _hydra(
        evaluate,
        "evaluation=bootstrap",
        "evaluation.replicates=20",
        "evaluation.folds=3",
        "metric=full",
        "criterion=closeness",
        "task=contraction",
        "progress=false",
        f"hydra.run.dir={root / 'train' / 'bootstrap'}",
    )
    _hydra(
        evaluate,
        "evaluation=cv",
        "evaluation.folds=3",
        "metric=full",
        "criterion=closeness",
        "task=contraction",
        "progress=false",
        f"hydra.sweep.dir={root / 'cv'}",
        multirun=True,
    )
    effects = root / "effects"
    effects.mkdir()
    pd.DataFrame(
        {
            "robot": ["planar3", "jaco7"],
            "metric": ["full", "diagonal"],
            "task": ["contraction", "expansion"],
            "shoulder_wrist": [0.63, np.nan],
            "shoulder_wrist_lo": [0.38, np.nan],
            "shoulder_wrist_hi": [0.75, np.nan],
            "elbow_cost": [0.72, 0.86],
        }
    ).to_csv(effects / "effects.csv", index=False)
    pd.DataFrame(
        {
            "claim": ["elbow most expensive", "wrist roll cheap <b>"],
            "paper": ["Sec. III-A", "Sec. IV"],
            "measurement": ["0.72 [0.60, 0.81]", "0.03 [0.00, 0.07]"],
            "verdict": ["holds", "holds"],
        }
    ).to_csv(effects / "claims.csv", index=False)
    return {"train": root / "train", "cv": root / "cv", "effects": effects, "root": root}


class _Page(HTMLParser):
    """Tables (caption, header, rows), every attribute that references something, ids, tags seen."""

    def __init__(self):
        super().__init__()
        self.tables, self.references, self.ids, self.tags = [], [], set(), set()
        self._cell = None

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        self.tags.add(tag)
        self.references += [
            (tag, key, value) for key, value in attrs.items() if key in ("src", "href", "action", "srcset", "data")
        ]
        if "id" in attrs:
            self.ids.add(attrs["id"])
        if tag == "table":
            self.tables.append({"caption": "", "header": [], "rows": []})
        elif tag == "tr":
            self.tables[-1]["rows"].append([])
        elif tag in ("td", "th", "caption"):
            self._cell = ""

    def handle_data(self, data):
        if self._cell is not None:
            self._cell += data

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self.tables[-1]["rows"][-1].append((tag, self._cell.strip()))
        elif tag == "caption":
            self.tables[-1]["caption"] = self._cell.strip()
        if tag in ("td", "th", "caption"):
            self._cell = None


def _parse(path: Path) -> _Page:
    page = _Page()
    page.feed(path.read_text(encoding="utf-8"))
    page.close()
    for table in page.tables:
        rows = [row for row in table["rows"] if row]
        table["header"] = [text for _, text in rows[0]]
        table["rows"] = [[text for _, text in row] for row in rows[1:]]
    return page


def _self_contained(page: _Page) -> list[str]:
    """The PNGs of the page; asserts that nothing else is referenced but in-page anchors."""
    assert not page.tags & {"script", "link", "iframe", "object", "embed"}
    pngs = []
    for tag, key, value in page.references:
        if key == "href":
            assert value.startswith("#") and value[1:] in page.ids, value
        else:
            assert (tag, key) == ("img", "src") and value.startswith("data:image/png;base64,"), value[:60]
            pngs.append(base64.b64decode(value.split(",", 1)[1], validate=True))
    assert all(png.startswith(b"\x89PNG\r\n\x1a\n") for png in pngs)
    return pngs


def test_report_of_a_training_sweep_with_a_bootstrap_and_the_effects(sweeps, tmp_path):
    out = tmp_path / "r" / "report.html"
    result = subprocess.run(
        [
            sys.executable,
            "scripts/report.py",
            str(sweeps["train"]),
            "--effects",
            str(sweeps["effects"]),
            "--out",
            str(out),
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    assert "wrote" in result.stdout
    page = _parse(out)
    pngs = _self_contained(page)
    assert len(pngs) == 1 + 4 + 1  # the tiles, four learned metrics' examples, the bars
    sweep, likelihood, effects, claims = page.tables
    assert likelihood["caption"] == "planar3: log-likelihood per answer" and len(likelihood["rows"]) == 4
    assert sweep["caption"] == "planar3"
    assert sweep["header"] == [
        "criterion",
        "task",
        "questions",
        "Euclidean",
        "diagonal",
        "full",
        "paper Euclidean",
        "paper full",
    ]
    records = {
        (r["metric"], r["task"]): r
        for r in (json.loads(p.read_text()) for p in sweeps["train"].glob("[0-9]-*/metrics.json"))
    }
    for row in sweep["rows"]:
        task = row[1]
        assert row[:3] == ["closeness", task, "18"]
        assert row[3:6] == [
            f"{records[('full', task)]['kl_euclidean']:.4f}",
            f"{records[('diagonal', task)]['kl_learned']:.4f}",
            f"{records[('full', task)]['kl_learned']:.4f}",
        ]
        assert row[6:] == [f"{x:.4f}" for x in PAPER_KL["planar3"]["closeness"][task]]
    assert [r[1] for r in sweep["rows"]] == ["contraction", "expansion"]
    written = pd.read_csv(sweeps["effects"] / "effects.csv")
    assert effects["header"] == list(written.columns) and len(effects["rows"]) == 2
    assert effects["rows"][0][:4] == ["planar3", "full", "contraction", "0.6300"] and effects["rows"][1][3] == "n/a"
    assert (
        claims["header"] == ["claim", "paper", "measurement", "verdict"]
        and claims["rows"][1][0] == "wrist roll cheap <b>"
    )
    text = out.read_text()
    assert "bootstrap intervals (20 replicates)" in text and "5 jobs found, 4 in the tables, 0 with problems." in text


def test_bootstrap_intervals_are_the_replicates_percentiles_on_the_training_bars(sweeps):
    bars, notes = sweep_bars(load_jobs(sweeps["train"]))
    bars = bars.set_index(["task", "bar"])
    replicates = pd.read_csv(sweeps["train"] / "bootstrap" / "replicates.csv")
    full = json.loads((sweeps["train"] / "bootstrap" / "metrics.json").read_text())
    assert full["replicates"] == len(replicates) == 20
    for bar, key in (("Euclidean", "kl_train_euclidean"), ("full", "kl_train_learned")):
        row = bars.loc[("contraction", bar)]
        assert [row["lower"], row["upper"]] == pytest.approx(np.percentile(replicates[key], [2.5, 97.5]), rel=1e-12)
        assert row["lower"] < row["upper"]
    assert bars.loc[("expansion", "full"), ["lower", "upper"]].isna().all()  # no bootstrap of that cell
    assert bars.loc[("contraction", "diagonal"), ["lower", "upper"]].isna().all()
    # the bar is the training run's KL on the data as collected, inside its interval
    training = [json.loads(p.read_text()) for p in sweeps["train"].glob("[0-9]-*/metrics.json")]
    full_contraction = next(r for r in training if (r["metric"], r["task"]) == ("full", "contraction"))
    assert bars.loc[("contraction", "full"), "kl"] == full_contraction["kl_learned"]
    assert len(notes) == 1


def test_report_of_a_cv_sweep_has_held_out_bars_with_standard_error_intervals(sweeps, tmp_path):
    out = tmp_path / "cv.html"
    write_report(sweeps["cv"], out)
    page = _parse(out)
    _self_contained(page)
    [table] = page.tables
    assert table["header"][-4:] == ["held-out truth", "held-out full", "paper Euclidean", "paper full"]
    cv = json.loads((job_folder(sweeps["cv"], 0) / "cv.json").read_text())
    bars = sweep_bars(load_jobs(sweeps["cv"]))[0].set_index("bar")
    kl = np.asarray(cv["heldout_kl_per_question"]["learned"])
    half = NORMAL_95 * np.std(kl, ddof=1) * np.sqrt(len(kl))
    assert bars.loc["held-out full", "kl"] == pytest.approx(cv["kl_heldout_learned"], rel=1e-12)
    assert bars.loc["held-out full", ["lower", "upper"]].tolist() == pytest.approx(
        [kl.sum() - half, kl.sum() + half], rel=1e-12
    )
    assert "+-1.96 standard errors" in out.read_text()


def test_a_sweep_without_cv_or_bootstrap_says_it_has_no_intervals(sweeps, tmp_path):
    sweep = tmp_path / "sweep"
    shutil.copytree(sweeps["train"], sweep, ignore=shutil.ignore_patterns("bootstrap"))
    write_report(sweep, tmp_path / "plain.html", examples=1)
    text = (tmp_path / "plain.html").read_text()
    assert "Intervals: none (the sweep has no cv or bootstrap jobs)." in text
    assert "The first 1 of the sweep&#x27;s 4 learned metrics are shown" in text
    assert len(_self_contained(_parse(tmp_path / "plain.html"))) == 1 + 1 + 1


def _fails(capsys, sweep: Path | str, out: Path | str, effects: Path | None = None) -> str:
    """The report of `sweep` as the command line makes it, failing: exit code 2, one stderr line."""
    with pytest.raises(SystemExit) as exit_info, command_line_errors():
        write_report(sweep, out, effects)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    return err


def test_errors_are_one_line_naming_the_path_and_the_expected_form(sweeps, tmp_path, capsys):
    out = str(tmp_path / "never.html")
    assert f"sweep directory '{tmp_path / 'missing'}' does not exist" in _fails(capsys, tmp_path / "missing", out)
    (tmp_path / "empty" / "notes").mkdir(parents=True)
    assert "no jobs (folders with .hydra/ or metrics.json)" in _fails(capsys, tmp_path / "empty", out)
    broken = tmp_path / "broken"
    shutil.copytree(sweeps["train"], broken)
    (job_folder(broken, 2) / "metrics.json").unlink()
    err = _fails(capsys, broken, out)
    assert (
        f"job '{job_folder(broken, 2)}' has no readable metrics.json" in err
        and "expected every job of the sweep finished" in err
    )
    bad = tmp_path / "bad_effects"
    shutil.copytree(sweeps["effects"], bad)
    effects = pd.read_csv(bad / "effects.csv")
    effects.rename(columns={"metric": "family"}).to_csv(bad / "effects.csv", index=False)
    err = _fails(capsys, sweeps["train"], out, bad)
    assert (
        f"{bad / 'effects.csv'} has the columns ['robot', 'family'," in err
        and "expected a CSV with the columns robot, metric, task" in err
    )
    effects.drop(columns="shoulder_wrist").to_csv(bad / "effects.csv", index=False)
    assert "interval columns ['shoulder_wrist_lo', 'shoulder_wrist_hi'] without their quantity" in _fails(
        capsys, sweeps["train"], out, bad
    )
    effects.to_csv(bad / "effects.csv", index=False)
    (bad / "claims.csv").write_text("claim,verdict\nx,holds\n")
    assert f"{bad / 'claims.csv'} lacks the columns ['paper', 'measurement']" in _fails(
        capsys, sweeps["train"], out, bad
    )
    (bad / "claims.csv").unlink()
    assert f"{bad / 'claims.csv'}: expected a CSV with the columns claim, paper" in _fails(
        capsys, sweeps["train"], out, bad
    )
    assert not Path(out).exists()
    # an output that cannot be written; a metrics.json value of the wrong type
    assert "/etc/hostname: a file stands where a folder is needed" in _fails(
        capsys, sweeps["train"], "/etc/hostname/report.html"
    )
    typed = tmp_path / "typed"
    shutil.copytree(sweeps["train"], typed)
    record = json.loads((job_folder(typed, 2) / "metrics.json").read_text())
    (job_folder(typed, 2) / "metrics.json").write_text(json.dumps({**record, "robot": 5}))
    assert "metrics.json: 'robot' is 5; expected text" in _fails(capsys, typed, out)


def test_the_report_takes_what_metric_effects_writes(sweeps, tmp_path):
    """The Section III table as scripts/metric_effects.py writes it (descriptor columns family and draws included):
    its package function, in-process (tests/test_analysis.py runs the script)."""
    effects = tmp_path / "effects"
    settings = effect_settings("planar3", starts=8, targets=1, draws=2)
    write_effect_tables("planar3", settings, effects, ["cheap_wrist:10"], progress=False)
    out = tmp_path / "report.html"
    write_report(sweeps["train"], out, effects)
    page = _parse(out)
    _self_contained(page)
    written = pd.read_csv(effects / "effects.csv")
    table = page.tables[2]  # after the KL and the likelihood tables
    assert table["header"] == list(written.columns) and len(table["rows"]) == len(written)
    assert {"family", "draws"} <= set(written.columns)
    assert [row[written.columns.get_loc("metric")] for row in table["rows"]] == written["metric"].tolist()
    assert len(page.tables[3]["rows"]) == len(pd.read_csv(effects / "claims.csv"))
