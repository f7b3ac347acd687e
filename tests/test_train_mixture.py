"""metriclearn-train metric=mixture in-process on the shipped planar3 naturalness contraction: what its run folder holds
(checked against direct computations), its config errors, a single run's per-answer likelihood, and a sweep holding a
mixture run and a full run read by the summary and the report."""

from __future__ import annotations

import csv
import glob
import json
import math
import re
import shutil
from pathlib import Path

import pytest
import torch
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

import metriclearn
from metriclearn.cli.mixture_run import print_mixture_summary
from metriclearn.cli.train import run
from metriclearn.data import PreferenceDataset, load_dataset
from metriclearn.data.simulated_groups import euclidean_minded
from metriclearn.errors import MetricLearnError
from metriclearn.reports.sweep_report import build_report
from metriclearn.reports.sweep_summary import load_jobs
from metriclearn.reports.sweep_tables import summarize_sweep

from checks import compose_config

REPO = Path(__file__).resolve().parents[1]
CELL = ("naturalness", "contraction")


def _run(output: Path, *overrides: str) -> dict:
    cfg = compose_config("config", "trainer.enable_progress_bar=false", *overrides)
    return run(cfg, output, overrides)


@pytest.fixture(scope="module")
def sweep(tmp_path_factory) -> Path:
    """A sweep folder with a full run (no logger) and a mixture run (TensorBoard) of the shipped cell."""
    root = tmp_path_factory.mktemp("sweep")
    _run(root / "0-metric=full", "logger=none")
    _run(root / "1-metric=mixture", "metric=mixture")  # the README's command: the default restarts
    return root


def _records(sweep: Path) -> tuple[dict, dict]:
    return tuple(
        json.loads((sweep / name / "metrics.json").read_text()) for name in ("0-metric=full", "1-metric=mixture")
    )


def _distances(M: torch.Tensor, start: torch.Tensor, choices: torch.Tensor, continuous: torch.Tensor) -> torch.Tensor:
    """||wrap(q_s - q_j)||^2_M written out: (n, m); continuous joints wrapped to (-pi, pi] by atan2."""
    z = start[:, None] - choices
    z = torch.where(continuous, torch.atan2(torch.sin(z), torch.cos(z)), z)
    return torch.einsum("nmi,ij,nmj->nm", z, M, z)


def _cell():
    data = load_dataset(REPO / "datasets" / "planar3_sim")
    return data, PreferenceDataset(data, *CELL)


def test_a_mixture_run_writes_the_documented_metrics_participants_and_tensorboard(sweep):
    full, record = _records(sweep)
    folder = sweep / "1-metric=mixture"
    table = (REPO / "docs" / "training.md").read_text().split("### metrics.json of a mixture run", 1)[1].split("###")[0]
    documented = {
        k
        for line in table.splitlines()
        if line.startswith("| `")
        for k in re.findall(r"`([a-z_0-9]+)`", line.split(" | ")[0])
    }
    assert documented == set(record)
    assert (record["metric"], record["checkpoint"], record["components_spec"]) == (
        "mixture",
        None,
        ["full", "euclidean"],
    )
    assert [c["label"] for c in record["components"]] == ["full", "euclidean"] and not (folder / "metric.ckpt").exists()
    assert math.isclose(sum(record["weights"]), 1.0, abs_tol=1e-12)
    assert record["kl_euclidean"] == pytest.approx(full["kl_euclidean"], rel=1e-12)  # the same questions
    data, dataset = _cell()
    with (folder / "participants.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    answered = sorted(set(data.responses[data.responses.criterion == CELL[0]].participant_id))
    assert [r["participant_id"] for r in rows] == answered and len(rows) == record["participants"] == 23
    posterior = torch.tensor(
        [[float(r["posterior_1_full"]), float(r["posterior_2_euclidean"])] for r in rows], dtype=torch.float64
    )
    torch.testing.assert_close(posterior.sum(1), torch.ones(23, dtype=torch.float64), atol=1e-12, rtol=0)
    # the marginal log-likelihood, written out from each participant's counts and the recorded components
    counts = dataset.participant_counts[[dataset.participant_ids.index(p) for p in answered]]
    batch = dataset.batch()
    continuous = metriclearn.robots.load("planar3").continuous
    per = torch.stack(
        [
            (
                counts
                * torch.log_softmax(
                    -_distances(
                        torch.tensor(c["matrix"], dtype=torch.float64), batch["start"], batch["choices"], continuous
                    ),
                    -1,
                )
            ).sum((1, 2))
            for c in record["components"]
        ],
        -1,
    )
    marginal = torch.logsumexp(per + torch.tensor(record["weights"], dtype=torch.float64).log(), -1)
    assert marginal.sum().item() == pytest.approx(record["log_likelihood"], rel=1e-9)
    assert record["log_likelihood_per_answer"] == pytest.approx(
        record["log_likelihood"] / counts.sum().item(), rel=1e-12
    )
    recorded = set(euclidean_minded(data, *CELL))
    classed = {p for p, r in zip(answered, posterior[:, 1].tolist()) if r > 0.5}
    groups = record["groups"]
    assert groups["euclidean_share_recorded"] == len(recorded) / 23
    assert groups["agreement"] == 1 - len(classed ^ recorded) / 23 and sorted(groups["misclassified"]) == sorted(
        classed ^ recorded
    )
    [events] = glob.glob(str(folder / "tensorboard" / "events.out.tfevents.*"))
    accumulator = EventAccumulator(events, size_guidance={"images": 0, "scalars": 0})
    accumulator.Reload()
    assert {"mixture/components", "mixture/responsibilities"} <= set(accumulator.Tags()["images"])
    assert [e.value for e in accumulator.Scalars("mixture/log_likelihood")] == pytest.approx(record["trace"], rel=1e-6)
    with pytest.raises(MetricLearnError, match=r"holds a mixture run .* read each component's M, beta and weight from"):
        metriclearn.load_metric(folder)
    with pytest.raises(MetricLearnError, match=r"holds a mixture run"):
        metriclearn.load_metric(folder / "metric.ckpt")


@pytest.mark.parametrize(
    "override, message",
    [
        ("metric.restarts=0", "metric.restarts=0; expected an integer >= 1"),
        ("metric.max_iter=2.5", "metric.max_iter=2.5; expected an integer >= 1"),
        ("metric.tolerance=0", "metric.tolerance=0; expected a finite number > 0"),
        ("metric.spread=-1", "metric.spread=-1; expected a finite number >= 0"),
        ("metric.lapse=0.05", "metric.lapse=0.05; expected true or false"),
        ("+metric.restart=3", "metric.restart=3: metric=mixture has no key 'restart'; expected only metric.family, "),
        ("metric.components=0", "metric.components=0; expected an int K >= 1 or a non-empty list"),
        ("metric.components=[full,cholesky]", "metric.components[1]: unknown component family 'cholesky'"),
        (
            "metric.components=[{family:euclidean,beta:0.0},{family:euclidean,beta:0.0}]",
            "metric.components[0] and components[1] are the same pinned component",
        ),
        (
            "metric.components=[{family:full,matrix:[[1.0]]}]",
            "metric.components[0]: matrix of shape (1, 1); expected 3 x 3",
        ),
        ("val_fraction=0.25", "val_fraction=0.25 with metric=mixture; a mixture is fitted to every question"),
    ],
)
def test_bad_mixture_keys_give_one_error_naming_the_key_and_no_result(override, message, tmp_path):
    with pytest.raises(MetricLearnError, match="^" + re.escape(message)):
        _run(tmp_path / "run", "metric=mixture", "logger=none", override)
    assert not (tmp_path / "run").exists() or list((tmp_path / "run").iterdir()) == []


@pytest.mark.parametrize("normalization", ["frobenius", "free"])
def test_a_single_runs_log_likelihood_per_answer_is_its_matrix_under_the_choice_model(normalization, tmp_path, sweep):
    record = (
        _records(sweep)[0]
        if normalization == "frobenius"
        else _run(tmp_path, "logger=none", f"metric.normalization={normalization}")
    )
    _, dataset = _cell()
    batch = dataset.batch()
    M = torch.tensor(record["matrix"], dtype=torch.float64)
    assert (torch.linalg.matrix_norm(M).item() == pytest.approx(1.0, rel=1e-12)) == (normalization == "frobenius")
    continuous = metriclearn.robots.load("planar3").continuous
    log_sigma = torch.log_softmax(-_distances(M, batch["start"], batch["choices"], continuous), -1)
    total = (batch["counts"] * log_sigma).sum().item()
    assert record["answers"] == batch["counts"].sum().item() == 414
    assert record["log_likelihood"] == pytest.approx(total, rel=1e-12)
    assert record["log_likelihood_per_answer"] == pytest.approx(total / 414, rel=1e-12)
    assert record["val_log_likelihood_per_answer"] is None


def test_the_summary_and_the_report_read_a_sweep_with_a_mixture_and_a_full_run(sweep, tmp_path):
    full, mixture = _records(sweep)
    summary = summarize_sweep(sweep, tmp_path / "out")
    assert summary.flagged == [] and summary.tabled == 2
    table = summary.tables["planar3"]
    assert list(table.columns) == ["questions", "Euclidean", "full", "mixture (full, euclidean)"]
    assert table.loc[CELL].tolist() == [18, full["kl_euclidean"], full["kl_learned"], mixture["kl_learned"]]
    likelihood = summary.likelihoods["planar3"]
    assert likelihood["run"].tolist() == ["full", "mixture (full, euclidean)"]
    assert likelihood["log-likelihood per answer"].tolist() == [
        full["log_likelihood_per_answer"],
        mixture["log_likelihood_per_answer"],
    ]
    assert likelihood["BIC"].iloc[1] == mixture["bic"] and math.isnan(likelihood["BIC"].iloc[0])
    assert likelihood["weights"].iloc[1] == ", ".join(f"{c['weight']:.3f}" for c in mixture["components"])
    assert (
        f"| naturalness | contraction | mixture (full, euclidean) | {mixture['log_likelihood_per_answer']:.4f} |"
        in summary.text
    )
    assert (tmp_path / "out" / "likelihood_table_planar3.csv").is_file()
    page = build_report(sweep, examples=0)
    assert "planar3: log-likelihood per answer" in page and "each component&#x27;s tiles, weight and beta" in page
    damaged = tmp_path / "damaged"
    shutil.copytree(sweep, damaged)
    with (damaged / "1-metric=mixture" / "participants.csv").open("a") as handle:
        handle.write("p99,0.5,0.5\n")
    [job] = [job for job in load_jobs(damaged) if job.problems]
    assert job.problems == ["participants.csv's SHA-256 is not the one metrics.json records (replaced or damaged)"]
    assert not job.tabled


def test_the_readme_shows_what_a_mixture_run_of_the_quickstart_cell_prints(sweep, capsys):
    """The README's block after ``<!-- mixture-command -->``, printed by the fixture's run of the same command."""
    text = (REPO / "README.md").read_text(encoding="utf-8").split("<!-- mixture-command -->", 1)[1]
    command, printed = re.findall(r"```[a-z]*\n(.*?)```", text, flags=re.S)[:2]
    assert command.strip() == "metriclearn-train metric=mixture"
    record = _records(sweep)[1]
    print_mixture_summary(record)
    assert capsys.readouterr().out.splitlines() == printed.rstrip("\n").splitlines()
