"""`MixtureSequentialDesign`: sequential information_gain where people differ, under a mixture estimate.

Where some participants answer by the Euclidean metric (a mixture [family, euclidean] of people,
`metriclearn.learning.mixture.mixture_fit.fit_mixture`), one metric fitted to everyone's answers
is pulled towards I/sqrt(d), and its samples ask what would tell such a metric apart. This design
keeps the answers per participant and every `refit_every` answers refits the mixture to all of
them (the participants who have answered), from its seeded restarts and from the last fit (`fit_mixture(...,
initial=...)`, the run of largest likelihood kept: a few more answers move the optimum little, so the estimate
stays in the best optimum found so far rather than jumping with whichever optimum the restarts reach
this time). Between refits it reads each participant's
responsibility r_p for the free component from the last fit (who has not answered yet: the free
component's weight; before the first fit: 1, the single-metric design).

The free component's estimate is a `SequentialDesign`'s (the MAP and Laplace approximation of the
paper's unit metric), updated after every answer from the answer counts weighted by r_p (the EM's
M-step for that component at the last responsibilities). The next question for participant p is
the pool row of largest I(Y; M) under the mixed choice model p_s = r_p softmax(-d_s) +
(1 - r_p) softmax(-d_euclidean) (`feature_information` with `share` and `other`): a question
teaches little about M when p is probably Euclidean-minded, and nothing where M does not act.
With `component`, the score is I(Y; M, z) instead, z the component participant p answers by
(`feature_information(..., component=True)`): it adds what the answer tells about z, so questions
the two components answer apart, which settle the responsibilities that weight all of p's answers,
score more while r_p is uncertain.
Both components are taken at the paper's unit scale (M_s and I/sqrt(d), beta 1, no lapse), as the
single-metric design takes its estimate: the fit's scales, from the few answers of a study's first
rounds, are not steady enough to sharpen the samples by.

>>> import torch
>>> from metriclearn import robots
>>> from metriclearn.design.pool import draw_pool
>>> pool = draw_pool(robots.load("planar3"), n_contraction=4, n_expansion=0, seed=0)
>>> design = MixtureSequentialDesign(pool, participants=2, family="diagonal", refit_every=2, max_iter=5)
>>> generator = torch.Generator().manual_seed(0)
>>> for person in (0, 1):
...     design.add(person, design.next_question(person, "contraction", generator), 0); design.update()
>>> design.shares.shape, design.refits
(torch.Size([2]), 1)
"""

from __future__ import annotations

import torch

from metriclearn.design.design_problem import DesignOptions
from metriclearn.design.information_gain import feature_information, matrix_coordinates
from metriclearn.design.pool import Pool
from metriclearn.design.selection import DEFAULT_OPTIONS
from metriclearn.design.sequential import SequentialDesign
from metriclearn.errors import MetricLearnError
from metriclearn.learning.mixture.mixture_data import MixtureData
from metriclearn.learning.mixture.mixture_fit import fit_mixture
from metriclearn.learning.mixture.mixture_result import MixtureFit
from metriclearn.model.choice_model import choice_probabilities

__all__ = ["MixtureSequentialDesign"]


class MixtureSequentialDesign:
    """Sequential information_gain over `pool` for `participants` people, the estimate a mixture [family,
    euclidean] refitted every `refit_every` answers (>= 1) with `restarts` restarts of at most `max_iter` EM
    iterations; `component`: score each question by I(Y; M, z), what the answer tells about M and about which
    component the participant answers by together (False: I(Y; M))."""

    def __init__(
        self,
        pool: Pool,
        participants: int,
        family: str | None = None,
        options: DesignOptions = DEFAULT_OPTIONS,
        refit_every: int = 1,
        restarts: int = 1,
        max_iter: int = 500,
        component: bool = False,
    ):
        checked = (("participants", participants), ("refit_every", refit_every), ("restarts", restarts))
        for name, value in (*checked, ("max_iter", max_iter)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise MetricLearnError(f"mixture design {name}={value!r}; expected an integer >= 1")
        self.single = SequentialDesign(pool, family, options)
        self.refit_every, self.restarts, self.max_iter = refit_every, restarts, max_iter
        self.component = component
        self.counts = torch.zeros(participants, len(pool), pool.m, dtype=torch.float64)
        self.shares = torch.ones(participants, dtype=torch.float64)
        single = self.single
        euclidean = torch.eye(pool.robot.dof, dtype=torch.float64) / pool.robot.dof**0.5
        self.other = choice_probabilities(euclidean, single.start, single.choices, single.continuous)
        self.refits, self._since = 0, 0
        self.fit: MixtureFit | None = None  # the last mixture fit, of the answers `fitted_counts` (P, N, m)
        self.fitted_counts: torch.Tensor | None = None

    def add(self, person: int, row: int, choice: int) -> None:
        """Record participant `person`'s answer `choice` (0..m-1) to pool row `row` (the free component's estimate
        reads it, weighted, at the next `update`)."""
        if not 0 <= person < len(self.counts):
            raise MetricLearnError(f"participant {person!r}; expected one of 0..{len(self.counts) - 1}")
        self.single.check_answer(row, choice)
        self.counts[person, row, choice] += 1.0
        self._since += 1

    def update(self) -> None:
        """Refit the mixture when `refit_every` answers have come since the last, then update the free component's
        estimate from the answer counts weighted by the responsibilities."""
        if self.refit_due:
            self.refit()
        self.single.set_counts(torch.einsum("p,pnm->nm", self.shares, self.counts))
        self.single.update()

    @property
    def refit_due(self) -> bool:
        """Whether `refit_every` answers have come since the last refit (the next `update` refits first)."""
        return self._since >= self.refit_every

    def refit(self) -> None:
        """Refit the mixture to every answer so far, warm-started from the last fit as one more start, and take each
        participant's responsibility from it."""
        answered = self.counts.sum((1, 2)) > 0
        asked = self.counts.sum((0, 2)) > 0
        counts = self.counts[answered][:, asked]
        ids = tuple(f"p{p}" for p in torch.nonzero(answered).flatten().tolist())
        single = self.single
        data = MixtureData(
            single.start[asked],
            single.choices[asked],
            counts,
            torch.ones(len(counts), dtype=torch.float64),
            ids,
            tuple(single.continuous),
        )
        components = [single.family, "euclidean"]
        fit = fit_mixture(data, components, restarts=self.restarts, max_iter=self.max_iter, initial=self.fit)
        self.fit, self.fitted_counts = fit, self.counts.clone()
        self.shares = torch.full_like(self.shares, fit.components[0].weight)
        self.shares[answered] = fit.responsibilities[:, 0]
        self.refits, self._since = self.refits + 1, 0

    def gains(self, person: int, task: str, generator: torch.Generator) -> torch.Tensor:
        """I(Y; M) (with `component`: I(Y; M, z)) of each pool row of `task` for participant `person`'s answer
        under the mixed choice model: (N_task,), in row order."""
        single = self.single
        rows = single.rows_of(task)
        samples = single.estimates[task].draw(single.options.samples, generator)
        coordinates = matrix_coordinates(samples)
        share = float(self.shares[person])
        return feature_information(coordinates, single.features_of(task), share, self.other[rows], self.component)

    def next_question(self, person: int, task: str, generator: torch.Generator) -> int:
        """The pool row of `task` whose answer by participant `person` is expected to tell the most about M."""
        return self.single.best_row(task, self.gains(person, task, generator))
