"""Recovery and power: how many participants and questions recover a planted metric.

A planted metric M (d, d), SPD and scaled to ||M||_F = 1, plays the population. Each replicate
study draws N new participants, each with their own metric around M
(`metriclearn.simulation.simulate.participant_metrics` with a `ParticipantVariation`), who answer the same
Q questions by `choice_probabilities(M_p, ..., beta, lapse)` and `torch.multinomial`; the
answer frequencies (Q, m) are fitted by `fit_batched` (one call per cell: the replicates are
its B problems) for each metric family, and each fit M_hat is scored by

- alignment tr(M M_hat) / (||M||_F ||M_hat||_F), 1 when M_hat is M up to scale;
- the scaled error ||M_hat / ||M_hat||_F - M / ||M||_F||_F. For unit matrices it is exactly
  sqrt(2 - 2 alignment), so it adds no information; it is reported because it is in the units
  of M's entries;
- each claim that holds for M (`metriclearn.evaluation.fit_claims`): whether it holds for M_hat.

The questions are given tensors or the first Q of a pool made once per seed by
`metriclearn.questions.generator.generate` (one task). A question of m choices constrains at most m - 1
directions of M; `directions` counts those the Q questions constrain, against the family's
d(d+1)/2 (full) or d (diagonal) `entries` (`metriclearn.evaluation.directions`).

>>> import torch
>>> table = recovery_table("planar3", torch.diag(torch.tensor([1.0, 2.0, 1.0])), families=["diagonal"],
...                        participants=[200], questions=[6], replicates=3, seed=0, criterion="naturalness")
>>> row = table.iloc[0]
>>> bool(row["alignment_mean"] > 0.9), int(row["directions"]), int(row["entries"]), float(row["claim:cost[elbow] is largest"])
(True, 3, 3, 1.0)
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch
from tqdm.auto import tqdm

from metriclearn import questions, robots
from metriclearn.data.format import question_tensors
from metriclearn.errors import MetricLearnError
from metriclearn.evaluation.directions import constrained_directions
from metriclearn.evaluation.fit_claims import Claim, paper_claims
from metriclearn.evaluation.mixture_recovery import MIXTURE, RecoveryMixture
from metriclearn.evaluation.quantities import matrix_quantities, normalised
from metriclearn.learning.batched_fit import fit_batched
from metriclearn.model.metrics import METRICS, NORMALIZATIONS
from metriclearn.projection.threads import torch_threads
from metriclearn.simulation.simulate import ParticipantVariation, answer_frequencies, per_cell, study_choices

__all__ = [
    "alignment",
    "participants_needed",
    "planted_claims",
    "recorded_simulation",
    "recovery_table",
    "scaled_error",
    "THRESHOLDS",
]

THRESHOLDS = (0.95, 0.99)  #: the alignments a designer asks about: ``reached_<t>`` columns, `participants_needed`

_CHUNK = 2_000_000  # answers simulated per chunk of replicates: bounds memory whatever N and Q


def alignment(planted: torch.Tensor, fitted: torch.Tensor) -> torch.Tensor:
    """tr(M M_hat) / (||M||_F ||M_hat||_F): planted (d, d), fitted (B, d, d) -> (B,)."""
    return (normalised(planted) * normalised(fitted)).sum((-2, -1))


def scaled_error(planted: torch.Tensor, fitted: torch.Tensor) -> torch.Tensor:
    """||M_hat / ||M_hat||_F - M / ||M||_F||_F: planted (d, d), fitted (B, d, d) -> (B,)."""
    return torch.linalg.matrix_norm(normalised(fitted) - normalised(planted))


def planted_claims(
    planted: torch.Tensor,
    robot: str | robots.Robot,
    task: str | None = None,
    criterion: str | None = None,
    claims: Sequence[str] = (),
) -> list[str]:
    """The claims to recover: the paper's for (robot, task, criterion) that are about M and true of the
    planted M (d, d), then `claims`, each of which must be true of it (else MetricLearnError)."""
    robot = _robot(robot)
    planted = torch.as_tensor(planted, dtype=torch.float64)
    values = matrix_quantities(planted[None], robot.joint_names)
    chosen = []
    if criterion is not None:
        for text in paper_claims(robot.name, task, criterion):
            claim = Claim.parse(text)
            if all(q in values for q in claim.quantities()) and bool(claim.holds(values)[0]):
                chosen.append(text)
    for text in claims:
        if not bool(Claim.parse(text).holds(values)[0]):
            raise MetricLearnError(
                f"claim {text!r} is false for the planted metric {planted.tolist()}; "
                "expected claims that hold for it (a recovery rate of a false claim means nothing)"
            )
        if text not in chosen:
            chosen.append(text)
    return chosen


def recovery_table(
    robot: str | robots.Robot,
    planted: torch.Tensor,
    families: Sequence[str] = ("full", "diagonal"),
    participants: Sequence[int] = (5, 10, 20, 50, 100, 200, 500, 1000),
    questions: Sequence[int] = (18, 36, 72, 200),
    replicates: int = 50,
    seed: int = 0,
    task: str = "contraction",
    criterion: str | None = None,
    claims: Sequence[str] = (),
    pool: tuple[torch.Tensor, torch.Tensor] | None = None,
    m: int = 4,
    cost_log_sd: float = 0.25,
    correlation_df: int | None = None,
    beta: float = 1.0,
    lapse: float = 0.05,
    euclidean_share: float = 0.0,
    normalization: str = "frobenius",
    threads: int | None = 1,
    progress: bool = False,
    on_cell: Callable[[pd.DataFrame], None] | None = None,
    components: int | Sequence | None = None,
    restarts: int = 2,
    mixture_lapse: bool = False,
) -> pd.DataFrame:
    """One row per (participants, questions, family): the recovery of `planted` (d, d) over `replicates` studies.

    Columns: family, participants, questions, replicates; alignment_mean/_low/_high and
    error_mean/_low/_high (mean, 2.5% and 97.5% percentiles over the replicates); ``reached_<t>``
    (share of studies whose alignment is at least t, for t in `THRESHOLDS`);
    euclidean_weight_mean/_low/_high (the mixture's Euclidean weight; NaN for a single model);
    converged (share of converged fits); directions and entries (`constrained_directions`); then
    ``claim:<text>`` (share of fits where the claim holds) for each of `planted_claims`.

    The family ``"mixture"`` fits each study's participants, each with their own answers, by a
    mixture of `components` (None: ``[full, euclidean]``) from `restarts` EM restarts (with
    `mixture_lapse`, its components with lapses of their own: the mixture's, not the simulation's `lapse`) and scores its
    free metric (`metriclearn.evaluation.mixture_recovery`); the other families fit the studies'
    pooled answer frequencies in `normalization`. `components` without the mixture family is a
    MetricLearnError.

    pool: start (n, d), choices (n, m, d) to take the first Q questions from; None: generated by
    `questions.generate(robot, ..., m, seed)` for `task`. The simulation defaults are the shipped
    datasets' (lapse 0.05, log-cost sd 0.25; beta and euclidean_share per cell: `recorded_simulation`). Deterministic for a seed: the answers of each N
    come from a generator seeded by (seed, N), so both families and every Q see the same
    participants (the first Q of their answers to the largest Q). `on_cell(rows)` gets each
    (participants, questions) cell's rows as soon as they are fitted. `threads`: torch threads
    during the call (`metriclearn.projection.threads.torch_threads`, None: unchanged); the fits are many
    small operations, and one thread is the fastest on a busy machine.
    """
    robot = _robot(robot)
    families = [_family(f) for f in families]
    if components is not None and MIXTURE not in families:
        raise MetricLearnError(
            f"components={components!r} but families={families}: the components are the mixture's; "
            f"expected {MIXTURE!r} among the families, or no components"
        )
    if mixture_lapse and MIXTURE not in families:
        raise MetricLearnError(
            f"mixture_lapse=True but families={families}: the lapses are the mixture's; expected {MIXTURE!r} among "
            "the families, or no lapse"
        )
    grid = _Grid(
        robot,
        _check_planted(planted, robot.dof),
        families,
        _counts(participants, "participants"),
        _counts(questions, "questions"),
        RecoveryMixture.of(components, robot.dof, restarts, mixture_lapse) if MIXTURE in families else None,
    )
    _check_settings(robot.dof, replicates, seed, beta, lapse, cost_log_sd, correlation_df, normalization, threads)
    texts = planted_claims(grid.planted, robot, task, criterion, claims)
    with torch_threads(threads):
        start, choices = _pool(robot, pool, max(grid.questions), task, m, seed)
        variation = ParticipantVariation(cost_log_sd, correlation_df, euclidean_share)
        cells = _Cells(
            grid, _Simulation(replicates, seed, variation, beta, lapse), start, choices, texts, normalization
        )
        return cells.table(progress, on_cell)


@dataclass(frozen=True)
class _Grid:
    """What a recovery table covers, checked: the robot, the planted metric (d, d) at unit Frobenius norm, the
    families fitted, the participant and question counts (sorted, distinct) and the mixture (None: not fitted)."""

    robot: robots.Robot
    planted: torch.Tensor
    families: list[str]
    participants: list[int]
    questions: list[int]
    mixture: RecoveryMixture | None = None

    def scored_family(self, family: str) -> str:
        """The metric family a fit of `family` is scored by: the mixture's free component's for the mixture."""
        return self.mixture.family if family == MIXTURE and self.mixture is not None else family


@dataclass(frozen=True)
class _Simulation:
    """How a cell's studies are simulated: `replicates` studies of new participants (`variation` around the planted
    metric, answering by `beta` and `lapse`), those of N participants from a generator seeded by (seed, N)."""

    replicates: int
    seed: int
    variation: ParticipantVariation
    beta: float
    lapse: float

    def picks(
        self, planted: torch.Tensor, start: torch.Tensor, choices: torch.Tensor, continuous: torch.Tensor, n: int
    ) -> torch.Tensor:
        """Every participant's choice (replicates, n, Q) in the studies of n participants to the questions (Q, ...)."""
        generator = torch.Generator().manual_seed(
            int(np.random.SeedSequence((self.seed, n)).generate_state(1, np.uint64)[0])
        )
        return _picks(
            planted, self.variation, start, choices, continuous, n, self.replicates, self.beta, self.lapse, generator
        )


@dataclass(frozen=True)
class _Cells:
    """The cells of a recovery table: the grid, how its studies are simulated, the question pool (start (Q, d),
    choices (Q, m, d), Q the largest count), the claims scored and the fits' normalization."""

    grid: _Grid
    simulation: _Simulation
    start: torch.Tensor
    choices: torch.Tensor
    texts: list[str]
    normalization: str

    def table(self, progress: bool, on_cell: Callable[[pd.DataFrame], None] | None) -> pd.DataFrame:
        """The table of `recovery_table`: each N's studies simulated once, then each (N, Q) cell fitted and passed to
        `on_cell` as it is done."""
        grid, continuous = self.grid, self.grid.robot.continuous
        _check_memory(max(grid.participants), *self.choices.shape)
        directions = {
            (f, q): constrained_directions(self.start[:q], self.choices[:q], grid.scored_family(f), continuous)
            for f in grid.families
            for q in grid.questions
        }
        total = len(grid.participants) * len(grid.questions) * len(grid.families)
        bar = tqdm(total=total, desc=f"{grid.robot.name} recovery", disable=not progress, unit="fit")
        rows = []
        for n in grid.participants:
            picks = self.simulation.picks(grid.planted, self.start, self.choices, continuous, n)
            for q in grid.questions:
                cell = []
                for family in grid.families:
                    cell.append(self._fitted(family, n, q, picks, directions[family, q]))
                    bar.update()
                cell = pd.DataFrame(cell)
                if on_cell is not None:
                    on_cell(cell)
                rows.append(cell)
        bar.close()
        return pd.concat(rows, ignore_index=True)

    def _fitted(
        self, family: str, n: int, q: int, picks: torch.Tensor, directions: tuple[int, int]
    ) -> dict[str, object]:
        """The row of one family's fits to the studies' answers to the first q questions, picks (replicates, n, Q)."""
        robot, grid = self.grid.robot, self.grid
        if family == MIXTURE and grid.mixture is not None:
            fits = grid.mixture.fit_studies(
                self.start[:q], self.choices[:q], picks[..., :q], robot.continuous.tolist(), self.simulation.seed
            )
            matrices, converged, weights = fits.matrices, fits.converged, fits.euclidean_weights
        else:
            fit = fit_batched(
                family,
                robot.dof,
                self.start[:q],
                self.choices[:q],
                answer_frequencies(picks[..., :q], self.choices.shape[1]),
                continuous=robot.continuous,
                normalization=self.normalization,
            )
            matrices, converged, weights = fit.matrices, fit.converged, None
        return _row(family, n, q, grid.planted, matrices, converged, directions, self.texts, robot.joint_names, weights)


def recorded_simulation(metadata: Mapping[str, Any], criterion: str, task: str, **overrides: Any) -> dict[str, Any]:
    """The simulation settings a dataset's metadata.yaml records for (criterion, task) (``ground_truth``: beta,
    lapse, variation; beta and the Euclidean-minded share may be per criterion and task, `simulate.per_cell`), each
    replaced by a given override that is not None (``correlation_df="none"``: no correlation variation)."""
    recorded = metadata.get("ground_truth") or {}
    variation = recorded.get("variation") or {}
    settings = {
        "beta": per_cell(recorded.get("beta", 1.0), criterion, task, "ground_truth.beta"),
        "lapse": recorded.get("lapse", 0.05),
        "cost_log_sd": variation.get("cost_log_sd", 0.25),
        "correlation_df": variation.get("correlation_df"),
        "euclidean_share": per_cell(
            variation.get("euclidean_share", 0.0), criterion, task, "ground_truth.variation.euclidean_share"
        ),
    }
    unknown = sorted(set(overrides) - set(settings))
    if unknown:
        raise MetricLearnError(f"unknown simulation settings {unknown}; expected {sorted(settings)}")
    for key, value in overrides.items():
        if value is not None:
            settings[key] = None if key == "correlation_df" and value == "none" else value
    return settings


def participants_needed(
    table: pd.DataFrame, questions: int, thresholds: Sequence[float] = THRESHOLDS, statistic: str = "low"
) -> pd.DataFrame:
    """The smallest N of the grid whose alignment reaches each threshold at `questions`, per family.

    statistic "low" (the default) reads the 2.5% percentile over the replicates: 97.5% of the
    simulated studies of N participants reach the threshold, the assurance a designer who runs
    one study needs; "mean" reads the average study, and a good share of studies of that N fall
    short of it (half, for a symmetric spread). N counts only when every larger N of the grid
    reaches it too (a noisy dip does not count as reached). Returns family, threshold,
    participants (None: not reached within the grid) and largest_in_grid.
    """
    if statistic not in ("low", "mean"):
        raise MetricLearnError(f"statistic={statistic!r}; expected 'low' (2.5% percentile) or 'mean'")
    available = sorted(set(table["questions"]))
    if questions not in available:
        raise MetricLearnError(f"questions={questions!r} is not in the table; it has questions {available}")
    found = []
    for family, rows in table[table["questions"] == questions].groupby("family", sort=False):
        rows = rows.sort_values("participants")
        values, counts = rows[f"alignment_{statistic}"].to_numpy(), rows["participants"].to_numpy()
        for threshold in thresholds:
            # reached from index k on: the suffix of the grid that stays at or above the threshold
            reached = np.flip(np.logical_and.accumulate(np.flip(values >= threshold)))
            first = int(counts[reached.argmax()]) if reached.any() else None
            found.append(
                {
                    "family": family,
                    "threshold": threshold,
                    "statistic": statistic,
                    "participants": first,
                    "largest_in_grid": int(counts.max()),
                }
            )
    frame = pd.DataFrame(found)
    frame["participants"] = pd.Series([f["participants"] for f in found], dtype=object)  # None stays None, not NaN
    return frame


def _robot(robot: str | robots.Robot) -> robots.Robot:
    return robots.load(robot) if isinstance(robot, str) else robot


def _family(family: str) -> str:
    if family not in METRICS and family != MIXTURE:
        raise MetricLearnError(
            f"unknown metric family {family!r}; expected one of {sorted(METRICS)} or {MIXTURE!r} (a mixture's free metric)"
        )
    return family


def _counts(values: Sequence[int], name: str) -> list[int]:
    values = list(values)
    if not values or not all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v >= 1 for v in values):
        raise MetricLearnError(f"{name}={values!r}; expected a non-empty list of integers >= 1")
    return sorted({int(v) for v in values})


def _check_settings(d, replicates, seed, beta, lapse, cost_log_sd, correlation_df, normalization, threads) -> None:
    """MetricLearnError naming the first setting out of its range."""
    if normalization not in NORMALIZATIONS:
        raise MetricLearnError(f"normalization={normalization!r}; expected one of {list(NORMALIZATIONS)}")
    if not (isinstance(replicates, int) and not isinstance(replicates, bool) and replicates >= 1):
        raise MetricLearnError(f"replicates={replicates!r}; expected an integer >= 1")
    if not (isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0):
        raise MetricLearnError(f"seed={seed!r}; expected an integer >= 0")
    if not beta > 0:
        raise MetricLearnError(f"beta={beta!r}; expected a positive rationality")
    if not 0.0 <= lapse <= 1.0:
        raise MetricLearnError(f"lapse={lapse!r}; expected a probability in [0, 1]")
    if not cost_log_sd >= 0:
        raise MetricLearnError(f"cost_log_sd={cost_log_sd!r}; expected a standard deviation >= 0")
    if correlation_df is not None and not (isinstance(correlation_df, int) and correlation_df >= d):
        raise MetricLearnError(
            f"correlation_df={correlation_df!r}; expected None (null in YAML) or an integer >= d = {d}"
        )
    if threads is not None and not (isinstance(threads, int) and threads >= 1):
        raise MetricLearnError(f"threads={threads!r}; expected None or an integer >= 1")


def _check_planted(planted: torch.Tensor, d: int) -> torch.Tensor:
    """The planted metric as float64 (d, d), exactly symmetric, ||.||_F = 1; MetricLearnError unless SPD."""
    m = torch.as_tensor(planted, dtype=torch.float64)
    if m.shape != (d, d):
        raise MetricLearnError(
            f"planted metric has shape {tuple(m.shape)}; expected ({d}, {d}) for the robot's {d} joints"
        )
    if not torch.isfinite(m).all() or not torch.allclose(m, m.T, rtol=0.0, atol=1e-9 * float(m.abs().max())):
        raise MetricLearnError(
            f"planted metric {m.tolist()} is not a finite symmetric matrix; expected an SPD (d, d) matrix"
        )
    m = (m + m.T) / 2
    if torch.linalg.eigvalsh(m).min() <= 0:
        raise MetricLearnError(
            f"planted metric {m.tolist()} is not positive definite (smallest eigenvalue "
            f"{torch.linalg.eigvalsh(m).min().item():.3g}); expected an SPD (d, d) matrix"
        )
    return m / torch.linalg.matrix_norm(m)


def _pool(robot: robots.Robot, pool, needed: int, task: str, m: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """start (Q, d), choices (Q, m, d): the given pool, or `needed` generated questions of `task`."""
    if pool is None:
        if task not in ("contraction", "expansion"):
            raise MetricLearnError(f"task={task!r}; expected 'contraction' or 'expansion'")
        counts = (
            {"n_contraction": needed, "n_expansion": 0}
            if task == "contraction"
            else {"n_contraction": 0, "n_expansion": needed}
        )
        table = questions.generate(robot, m=m, seed=seed, progress=False, **counts)
        _, start, choices = question_tensors(table, robot.joint_names, m, robot.workspace_dim)
        return start, choices
    start, choices = (torch.as_tensor(x, dtype=torch.float64) for x in pool)
    d = robot.dof
    if (
        start.ndim != 2
        or start.shape[1] != d
        or choices.ndim != 3
        or choices.shape[0] != start.shape[0]
        or choices.shape[2] != d
    ):
        raise MetricLearnError(
            f"pool start {tuple(start.shape)}, choices {tuple(choices.shape)}; expected (n, {d}) and (n, m, {d})"
        )
    if needed > start.shape[0]:
        raise MetricLearnError(
            f"questions={needed} but the pool holds {start.shape[0]} questions; expected at most that many"
        )
    return start[:needed], choices[:needed]  # no answers simulated to questions no cell asks


#: Bytes a simulated answer takes at its peak per (participant, question, choice): the choice's difference to the
#: start (d float64s), its cost and probability.
def _answer_bytes(d: int) -> int:
    return 8 * (d + 2)


def available_memory() -> int | None:
    """Bytes of memory the system can give now (Linux's MemAvailable), else its physical memory, else None."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, OSError, ValueError):
        return None


def _check_memory(n: int, questions: int, m: int, d: int) -> None:
    """Refuse a study size whose simulation (one chunk of replicates) cannot fit in memory, naming what it needs."""
    answers = max(1, _CHUNK // (n * questions)) * n * questions  # one chunk of studies, as `_frequencies` draws them
    need, available = answers * m * _answer_bytes(d), available_memory()
    if available is not None and need > available:
        raise MetricLearnError(
            f"participants={n}: simulating one study needs about {need / 1e9:.1f} GB of memory ({n:,} "
            f"participants x {questions} questions x {m} choices), and {available / 1e9:.1f} GB is "
            "available; use fewer participants"
        )


def _picks(planted, variation, start, choices, continuous, n, replicates, beta, lapse, generator) -> torch.Tensor:
    """Every participant's choice (replicates, n, Q) in `replicates` studies of n new participants each."""
    costs = planted.diagonal()
    correlations = planted / (costs[:, None] * costs[None, :]).sqrt()
    correlations.fill_diagonal_(1.0)
    chunk = max(1, _CHUNK // (n * choices.shape[0]))
    out = []
    for first in range(0, replicates, chunk):
        r = min(chunk, replicates - first)
        # each of the r studies its own Euclidean-minded count, as in a dataset's simulation
        out.append(
            study_choices(costs, correlations, variation, start, choices, continuous, n, r, beta, lapse, generator)
        )
    return torch.cat(out)


def _row(family, n, q, planted, fitted, converged, directions, texts, joint_names, weights=None) -> dict[str, object]:
    """A table row: fitted (B, d, d), converged (B,), weights (B,) the mixture's Euclidean weights (None: NaN)."""
    a, e = alignment(planted, fitted), scaled_error(planted, fitted)
    percentiles = torch.tensor([0.025, 0.975], dtype=torch.float64)
    row: dict[str, object] = {"family": family, "participants": n, "questions": q, "replicates": len(fitted)}
    for name, values in (("alignment", a), ("error", e)):
        low, high = torch.quantile(values, percentiles).tolist()
        row |= {f"{name}_mean": values.mean().item(), f"{name}_low": low, f"{name}_high": high}
    row |= {f"reached_{t:g}": (a >= t).to(torch.float64).mean().item() for t in THRESHOLDS}
    low, high = torch.quantile(weights, percentiles).tolist() if weights is not None else (math.nan, math.nan)
    mean = weights.mean().item() if weights is not None else math.nan
    row |= {"euclidean_weight_mean": mean, "euclidean_weight_low": low, "euclidean_weight_high": high}
    row |= {
        "converged": converged.to(torch.float64).mean().item(),
        "directions": directions[0],
        "entries": directions[1],
    }
    values = matrix_quantities(fitted, joint_names)
    for text in texts:
        row[f"claim:{text}"] = Claim.parse(text).holds(values).to(torch.float64).mean().item()
    return row
