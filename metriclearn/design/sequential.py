"""`SequentialDesign`: information_gain one question at a time, the estimate updated from every answer so far.

The pool passes the generator's filters once, when the design is made (`check_pool`), and each
candidate's `distance_features` are computed then too; after that each step only scores (one
matrix product of the samples' coordinates with the features). Per task the design holds the
answer counts of the pool's rows (N, m) and an estimate, version 0 the family prior around the Euclidean metric
(`ParameterGaussian.around_euclidean`). `update()` refits every task with answers from all of them
(the per-answer likelihood: the counts weight each question, so rows asked unequally often are
fitted as they were answered) to the MAP estimate under the family prior, warm-started from the
current estimate with at most `options.update_iterations` almost undamped Newton steps, and
takes the Laplace approximation there (`metriclearn.design.laplace.laplace_fit`, prior_sd: the
prior's precision added, so directions the answers do not bind yet keep the prior's spread). One
more answer moves the MAP little, so a step or two from the last estimate reach it; a fit cut off
at the limit is taken up again by the next update, and `settled` says whether every task's fit has
stopped by `UPDATE_RULE` at its current answers (a task settled at its answers keeps its
estimate). `next_question(task, generator)` is the pool row of that task of largest I(Y; M)
under `options.samples` draws of the current estimate (ties to the lower row). A row can be chosen again: several answers to one question
are what the paper's design collects too.

>>> import torch
>>> from metriclearn import robots
>>> from metriclearn.design.pool import draw_pool
>>> design = SequentialDesign(draw_pool(robots.load("planar3"), n_contraction=4, n_expansion=0, seed=0), "diagonal")
>>> row = design.next_question("contraction", torch.Generator().manual_seed(0))
>>> design.add(row, 0); design.update(); design.version
1
"""

from __future__ import annotations

from collections.abc import Collection

import torch

from metriclearn.design.design_problem import DesignOptions
from metriclearn.design.information_gain import distance_features, feature_information, matrix_coordinates
from metriclearn.design.laplace import laplace_fit
from metriclearn.design.pool import Pool, check_pool
from metriclearn.design.posterior import ParameterGaussian
from metriclearn.design.selection import DEFAULT_OPTIONS
from metriclearn.errors import MetricLearnError
from metriclearn.learning.levenberg_marquardt import ConvergenceRule
from metriclearn.simulation.paper_tables import PAPER_FAMILY

__all__ = ["UPDATE_RULE", "SequentialDesign"]

#: When an update's fit has stopped: max |gradient| <= 1e-4 puts it within 1e-4 prior_sd^2 of the MAP in every
#: direction (the curvature is at least the prior's 1 / prior_sd^2), far inside the posterior's spread; from the
#: last estimate, one more answer's gradient (about 1) falls to about 1e-4 in two Newton steps, quadratically.
UPDATE_RULE = ConvergenceRule(tolerance_grad=1e-4)


class SequentialDesign:
    """The sequential information_gain design over a fixed `pool` for metric `family` (None: the paper's)."""

    def __init__(self, pool: Pool, family: str | None = None, options: DesignOptions = DEFAULT_OPTIONS):
        check_pool(pool)
        self.pool, self.options = pool, options
        self.family = family or PAPER_FAMILY[pool.robot.name]
        _, self.start, self.choices = pool.tensors()
        self.continuous = pool.robot.continuous.tolist()
        self.counts = torch.zeros(len(pool), pool.m, dtype=torch.float64)
        self.version = 0
        prior = ParameterGaussian.around_euclidean(self.family, pool.robot.dof, options.prior_sd, options.normalization)
        self.estimates: dict[str, ParameterGaussian] = {task: prior for task in dict.fromkeys(pool.tasks)}
        self._rows = {task: torch.tensor([i for i, t in enumerate(pool.tasks) if t == task]) for task in self.estimates}
        features = distance_features(self.start, self.choices, self.continuous)
        self._features = {task: features[rows] for task, rows in self._rows.items()}
        # per task, the answer counts its estimate was fitted to, once that fit has stopped (None: not settled)
        self._settled: dict[str, torch.Tensor | None] = {task: None for task in self._rows}

    def check_answer(self, row: int, choice: int) -> None:
        """MetricLearnError unless `row` is a pool row and `choice` one of its m candidates (0..m-1)."""
        if not (0 <= row < len(self.pool) and 0 <= choice < self.pool.m):
            raise MetricLearnError(
                f"answer (pool row {row!r}, choice {choice!r}); expected a row in 0..{len(self.pool) - 1} and a "
                f"choice in 0..{self.pool.m - 1}"
            )

    def add(self, row: int, choice: int) -> None:
        """Record one answer: choice `choice` (0..m-1) to pool row `row`."""
        self.check_answer(row, choice)
        self.counts[row, choice] += 1.0

    def set_counts(self, counts: torch.Tensor) -> None:
        """Replace every answer count at once: (N, m), e.g. all the answers a survey has stored."""
        if counts.shape != self.counts.shape or bool((counts < 0).any()):
            raise MetricLearnError(
                f"answer counts of shape {tuple(counts.shape)}; expected non-negative counts {tuple(self.counts.shape)}"
            )
        self.counts = counts.to(torch.float64).clone()

    @property
    def settled(self) -> bool:
        """Whether every task's estimate is a stopped fit of its current answers (or it has none): `update` would
        change nothing."""
        return all(self._is_settled(task) for task in self._rows)

    def _is_settled(self, task: str) -> bool:
        counts, fitted = self.counts[self._rows[task]], self._settled[task]
        return not bool(counts.any()) if fitted is None else torch.equal(counts, fitted)

    def update(self) -> None:
        """Take each task not `settled` at most `options.update_iterations` solver steps from its estimate towards the
        MAP of its answers, with its Laplace estimate there; the version goes up by one."""
        estimates = dict(self.estimates)
        for task, rows in self._rows.items():
            if self._is_settled(task):
                continue
            counts = self.counts[rows]
            asked = counts.sum(-1) > 0
            fit = laplace_fit(
                self.family,
                self.start[rows[asked]],
                self.choices[rows[asked]],
                counts[asked],
                self.continuous,
                self.options.normalization,
                initial=self.estimates[task].mean,
                prior_sd=self.options.prior_sd,
                max_iterations=self.options.update_iterations,
                rule=UPDATE_RULE,
            )
            estimates[task] = fit.posterior
            self._settled[task] = counts if fit.stopped else None
        self.estimates, self.version = estimates, self.version + 1  # a new mapping: one published earlier stays whole

    def _check_task(self, task: str) -> None:
        if task not in self._rows:
            raise MetricLearnError(f"task {task!r} has no candidates in the pool; it has {sorted(self._rows)}")

    def rows_of(self, task: str) -> torch.Tensor:
        """The pool rows of `task`: (N_task,) long, in row order."""
        self._check_task(task)
        return self._rows[task]

    def features_of(self, task: str) -> torch.Tensor:
        """The `distance_features` of the pool rows of `task`: (N_task, m, d(d+1)/2)."""
        self._check_task(task)
        return self._features[task]

    def gains(self, task: str, generator: torch.Generator, estimate: ParameterGaussian | None = None) -> torch.Tensor:
        """I(Y; M) of each pool row of `task` under `estimate` (None: the current one): (N_task,), in row order."""
        features = self.features_of(task)
        samples = (estimate or self.estimates[task]).draw(self.options.samples, generator)
        return feature_information(matrix_coordinates(samples), features)

    def next_question(
        self,
        task: str,
        generator: torch.Generator,
        exclude: Collection[int] = (),
        estimate: ParameterGaussian | None = None,
    ) -> int:
        """The pool row of `task`, not one of `exclude`, whose answer is expected to tell the most about its metric
        (under `estimate`, None: the current one; a survey passes the estimate it published while `update` runs)."""
        return self.best_row(task, self.gains(task, generator, estimate), exclude)

    def best_row(self, task: str, scores: torch.Tensor, exclude: Collection[int] = ()) -> int:
        """The pool row of `task`, not one of `exclude`, of the largest score (`gains(task, ...)`, (N_task,))."""
        rows, excluded = self._rows[task].tolist(), set(exclude)
        left = [k for k, row in enumerate(rows) if row not in excluded]
        if not left:
            raise MetricLearnError(
                f"every pool row of task {task!r} is excluded; the pool has {len(rows)} of that task"
            )
        return rows[left[int(torch.argmax(scores[left]))]]  # argmax: the first of equal maxima
