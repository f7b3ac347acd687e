"""metriclearn-train's Lightning fit and `fit_batched` agree on every cell of the shipped grid: one solver, one rule.

Every cell the shipped training grid fits (datasets/planar3_sim and datasets/jaco7_sim; every
criterion and task; the euclidean, diagonal and full families, as conf/ sets them) is fitted
twice: by `metriclearn.cli.train.run`, the Lightning route of ``metriclearn-train`` with its
shipped config (no logger), and by one `fit_batched` call per dataset and family that holds all
of its cells as problems, the cells' questions side by side and each problem weighting its own.
Both converge, and their KLs agree to 1e-9.
"""

from __future__ import annotations

import contextlib
import io

import pytest
import torch

from metriclearn import robots
from metriclearn.cli.train import run
from metriclearn.data import PreferenceDataset, load_dataset
from metriclearn.learning.batched_fit import fit_batched

from checks import compose_config
from simulated_datasets import single_thread

DATASETS = ("planar3_sim", "jaco7_sim")
FAMILIES = ("euclidean", "diagonal", "full")
TASKS = ("contraction", "expansion")
AGREEMENT = 1e-9  # in the summed KL of a cell


def _side_by_side(batches: list[dict[str, torch.Tensor]]) -> tuple[torch.Tensor, ...]:
    """The cells' questions one after another, and per cell (problem) its answer frequencies and weights: start
    (N, d), choices (N, m, d), probs (B, N, m) (uniform on the other cells' questions, which weigh 0), weights (B, N)."""
    start, choices = (torch.cat([batch[key] for batch in batches]) for key in ("start", "choices"))
    m = choices.shape[1]
    probs = torch.full((len(batches), len(start), m), 1.0 / m, dtype=torch.float64)
    weights = torch.zeros(len(batches), len(start), dtype=torch.float64)
    first = 0
    for b, batch in enumerate(batches):
        rows = slice(first, first + len(batch["probs"]))
        probs[b, rows], weights[b, rows] = batch["probs"], 1.0
        first = rows.stop
    return start, choices, probs, weights


def _config(dataset: str, family: str):
    """The shipped config of the dataset and family, but for the logger and progress bar."""
    overrides = [f"dataset={dataset}", f"metric={family}", "logger=none", "trainer.enable_progress_bar=false"]
    return compose_config("config", *overrides)


@pytest.mark.parametrize("family", FAMILIES)
@pytest.mark.parametrize("dataset", DATASETS)
def test_the_lightning_fit_and_the_batched_fit_agree_on_every_cell(dataset, family, tmp_path):
    data = load_dataset(f"datasets/{dataset}")
    robot = robots.load(data.robot)
    cells = [(criterion, task) for criterion in data.criteria for task in TASKS]
    batches = [PreferenceDataset(data, criterion, task).batch() for criterion, task in cells]
    with single_thread():
        fit = fit_batched(family, robot.dof, *_side_by_side(batches), continuous=robot.continuous.tolist())
    cfg = _config(dataset, family)
    for b, (criterion, task) in enumerate(cells):
        cfg.criterion, cfg.task = criterion, task
        with contextlib.redirect_stdout(io.StringIO()):  # each run prints its metric
            record = run(cfg, tmp_path / f"{criterion}-{task}")
        assert (record["criterion"], record["task"], record["metric"]) == (criterion, task, family)
        assert record["n_train"] == len(batches[b]["probs"])
        assert record["converged"] and bool(fit.converged[b]), (criterion, task)
        assert abs(record["kl_learned"] - fit.kl[b].item()) <= AGREEMENT, (criterion, task)
