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

import pandas as pd
import torch
from tqdm.auto import tqdm

from metriclearn import robots
from metriclearn.errors import MetricLearnError
from metriclearn.evaluation.directions import constrained_directions
from metriclearn.evaluation.fit_claims import Claim, paper_claims
from metriclearn.evaluation.mixture_recovery import MIXTURE, RecoveryMixture
from metriclearn.evaluation.quantities import matrix_quantities
from metriclearn.evaluation.recovery_inputs import (
    check_settings,
    checked_counts,
    checked_family,
    checked_planted,
    question_pool,
    robot_of,
)
from metriclearn.evaluation.recovery_scores import score_row
from metriclearn.evaluation.recovery_studies import StudySimulation, check_memory, recorded_simulation
from metriclearn.learning.batched_fit import fit_batched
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
    robot = robot_of(robot)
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
    robot = robot_of(robot)
    families = [checked_family(f) for f in families]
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
        checked_planted(planted, robot.dof),
        families,
        checked_counts(participants, "participants"),
        checked_counts(questions, "questions"),
        RecoveryMixture.of(components, robot.dof, restarts, mixture_lapse) if MIXTURE in families else None,
    )
    check_settings(robot.dof, replicates, seed, beta, lapse, cost_log_sd, correlation_df, normalization, threads)
    texts = planted_claims(grid.planted, robot, task, criterion, claims)
    with torch_threads(threads):
        start, choices = question_pool(robot, pool, max(grid.questions), task, m, seed)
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
