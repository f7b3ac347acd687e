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

from collections.abc import Callable, Sequence
from dataclasses import dataclass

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
from metriclearn.evaluation.quantities import matrix_quantities
from metriclearn.evaluation.recovery_scores import score_row
from metriclearn.evaluation.recovery_studies import StudySimulation, check_memory, recorded_simulation
from metriclearn.learning.batched_fit import fit_batched
from metriclearn.model.metrics import METRICS, NORMALIZATIONS
from metriclearn.projection.threads import torch_threads
from metriclearn.simulation.simulate import ParticipantVariation, answer_frequencies

# recorded_simulation stays importable from here, where scripts/bench_mixture_selection.py reads it
__all__ = ["planted_claims", "recorded_simulation", "recovery_table"]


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
            grid, StudySimulation(replicates, seed, variation, beta, lapse), start, choices, texts, normalization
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
class _Cells:
    """The cells of a recovery table: the grid, how its studies are simulated, the question pool (start (Q, d),
    choices (Q, m, d), Q the largest count), the claims scored and the fits' normalization."""

    grid: _Grid
    simulation: StudySimulation
    start: torch.Tensor
    choices: torch.Tensor
    texts: list[str]
    normalization: str

    def table(self, progress: bool, on_cell: Callable[[pd.DataFrame], None] | None) -> pd.DataFrame:
        """The table of `recovery_table`: each N's studies simulated once, then each (N, Q) cell fitted and passed to
        `on_cell` as it is done."""
        grid, continuous = self.grid, self.grid.robot.continuous
        check_memory(max(grid.participants), *self.choices.shape)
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
        return score_row(
            family, n, q, grid.planted, matrices, converged, directions, self.texts, robot.joint_names, weights
        )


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
