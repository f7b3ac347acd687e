"""The adaptive survey's design: the next question per participant, the estimate refitted in a background thread.

`AdaptiveSurvey(data, store, options)` holds a `metriclearn.design.sequential.SequentialDesign`
over the pool (the served dataset's questions, `metriclearn.survey.pool_folder.dataset_pool`,
checked against the generator's filters once, at start-up). `choose(pending)` picks the question
for a participant's open position (`metriclearn.survey.served.Pending`): the pool row of the
page's task, not yet served to them, of largest information gain under the estimate last
published, with a choice order from the operating system's randomness; it records the policy,
the pool index and that estimate's version on the page. The gains are computed once per
published estimate, by the worker thread when it publishes (every pool row of every task,
posterior samples seeded by the options' seed and the version), so a request only picks the best
row not yet served to its participant: simultaneous participants do not each score the pool.

The estimate is updated by one worker thread, never on a request's thread: `answered()` (called
after an answer is committed) wakes it; it reads every stored answer of the survey's first
criterion (`AnswerStore.design_counts`), refits warm-started (`SequentialDesign.update`) and
publishes the new estimate and its version; an update takes at most a few solver steps
(`DesignOptions.update_iterations`), and the worker goes on updating until the fit has settled.
Answers that arrive while it fits wake it again, so the next fit includes them: no answer is left
out, and several answers can share one fit. A fit
that fails is reported on stderr and the last estimate stays in use.
"""

from __future__ import annotations

import hashlib
import random
import threading
import traceback
from dataclasses import dataclass
from typing import Any

import torch

from metriclearn.data import PreferenceData
from metriclearn.design.posterior import ParameterGaussian
from metriclearn.design.sequential import SequentialDesign
from metriclearn.errors import MetricLearnError
from metriclearn.survey.pool_folder import dataset_pool
from metriclearn.survey.served import Pending
from metriclearn.survey.store import AnswerStore

__all__ = ["POLICIES", "AdaptiveOptions", "AdaptiveSurvey", "Published"]

#: The adaptive policies `metriclearn-survey serve --adaptive` knows.
POLICIES = ("information_gain",)


@dataclass(frozen=True)
class AdaptiveOptions:
    """The policy, the questions each participant answers, the metric family (None: the paper's for the robot) and
    the seed of the gains' posterior samples."""

    policy: str = "information_gain"
    questions: int = 12
    family: str | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        if self.policy not in POLICIES:
            raise MetricLearnError(f"--adaptive {self.policy!r} is unknown; expected one of {list(POLICIES)}")
        if isinstance(self.questions, bool) or not isinstance(self.questions, int) or self.questions < 1:
            raise MetricLearnError(f"--questions {self.questions!r}: expected a positive number of questions")


@dataclass(frozen=True)
class Published:
    """An estimate the worker published: its version, per-task posterior and every pool row's information gain
    under it, per task ((N_task,), in the task's row order)."""

    version: int
    estimates: dict[str, ParameterGaussian]
    gains: dict[str, torch.Tensor]


class AdaptiveSurvey:
    """The design of one served survey over `data`'s questions, its answers in `store`."""

    def __init__(self, data: PreferenceData, store: AnswerStore, options: AdaptiveOptions):
        self.store, self.options, self.m = store, options, data.m
        self.design = SequentialDesign(dataset_pool(data), options.family)
        self.question_ids: list[int] = data.questions["question_id"].tolist()
        self.row_of = {q: row for row, q in enumerate(self.question_ids)}
        self.tasks = list(dict.fromkeys(data.questions["task"].tolist()))
        smallest = min(self.design.pool.tasks.count(task) for task in self.tasks)
        if -(-options.questions // len(self.tasks)) > smallest:  # the tasks take the positions in turn
            raise MetricLearnError(
                f"--questions {options.questions}: a participant is asked each pool question at most once, the "
                f"tasks {self.tasks} in turn, and the pool has {smallest} of its smallest task; expected at most "
                f"{smallest * len(self.tasks)}"
            )
        self.criterion = data.criteria[0]
        self._lock = threading.Lock()
        self._wake, self._stopping = threading.Event(), False
        self._refit()  # answers a restarted server already holds
        self._thread = threading.Thread(target=self._work, name="metriclearn-design", daemon=True)
        self._thread.start()

    def published(self) -> Published:
        """The estimate as last published, with its gains."""
        with self._lock:
            return self._published

    def choose(self, pending: Pending) -> dict[str, Any]:
        """The question page for `pending`'s open position: the most informative pool row of its task not yet served."""
        published = self.published()
        exclude = {self.row_of[q] for q in pending.served}
        row = self.design.best_row(pending.task, published.gains[pending.task], exclude)
        return {
            "kind": "question",
            "question_position": pending.position,
            "task": pending.task,
            "question_id": self.question_ids[row],
            "choice_order": random.SystemRandom().sample(range(self.m), self.m),
            "policy": self.options.policy,
            "pool_index": row,
            "estimate_version": published.version,
        }

    def answered(self) -> None:
        """An answer was committed: the worker refits (again, if it is fitting now)."""
        self._wake.set()

    def close(self) -> None:
        """Stop the worker (after the fit it is in, if any)."""
        self._stopping = True
        self._wake.set()
        self._thread.join(timeout=60)

    def _work(self) -> None:
        while True:
            self._wake.wait()
            if self._stopping:
                return
            self._wake.clear()  # before reading the answers: one committed after this wakes the next round
            try:
                self._refit()
            except Exception:  # a defect or a fit that failed: reported, the last estimate stays in use
                traceback.print_exc()

    def _refit(self) -> None:
        counts = torch.zeros(len(self.question_ids), self.m, dtype=torch.float64)
        for row, choice, count in self.store.design_counts(self.criterion):
            counts[row, choice] = float(count)
        if counts.sum() > 0:
            self.design.set_counts(counts)
            self.design.update()
        version, estimates = self.design.version, self.design.estimates
        gains = {}
        for task in self.tasks:
            seed = hashlib.sha256(f"{self.options.seed}/{version}/{task}".encode()).digest()
            generator = torch.Generator().manual_seed(int.from_bytes(seed[:7], "big"))
            gains[task] = self.design.gains(task, generator, estimates[task])
        with self._lock:
            self._published = Published(version, estimates, gains)
        if not self.design.settled:  # an update takes a few solver steps: the next goes on from there
            self._wake.set()
