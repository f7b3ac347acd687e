"""A power study: how many participants recover a planted metric, per family and number of questions.

`PowerOptions` names the study: the robot, criterion and task, the planted metric
(``ground_truth``: the population metric recorded in the dataset's metadata.yaml for the criterion
and task; or a file, `read_matrix`), the dataset whose recorded simulation settings (beta, lapse,
participant variation; `metriclearn.evaluation.recovery_studies.recorded_simulation`) the studies use, each
of them replaceable, and the grid. `run_power_study` simulates `replicates` studies per grid cell,
fits each family (`metriclearn.evaluation.recovery.recovery_table`) and writes, into a new folder,

- ``settings.json``: the command, the planted metric, the simulation settings and the claims
  (checked, and the paper's not checked: about the evaluation, or false of the planted metric);
- ``power.csv``: the table, one row per (participants, questions, family), each cell's rows
  appended (flushed and fsynced, `CellWriter`) as soon as it is fitted, so an interrupted run
  keeps every finished cell.

`participants_needed_text` answers the study's question: the participants needed for alignment
0.95 and 0.99 per family, read from the 2.5% percentile (97.5% of studies reach it) and from the mean;
`PowerStudy.text` is the table with that answer. The figure of the folder is
`metriclearn.reports.power_report`'s.

>>> PowerOptions(robot="jaco7").dataset_path().name
'jaco7_sim'
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch

from metriclearn import robots
from metriclearn.data import load_dataset
from metriclearn.errors import MetricLearnError
from metriclearn.evaluation.fit_claims import paper_claims
from metriclearn.evaluation.recovery import planted_claims, recovery_table
from metriclearn.evaluation.recovery_scores import participants_needed
from metriclearn.evaluation.recovery_studies import recorded_simulation
from metriclearn.learning.durable_files import append_text

__all__ = [
    "SETTINGS",
    "TABLE",
    "CellWriter",
    "PowerInputs",
    "PowerOptions",
    "PowerStudy",
    "participants_needed_text",
    "read_matrix",
    "run_power_study",
]

TABLE, SETTINGS = "power.csv", "settings.json"


@dataclass(frozen=True)
class PowerOptions:
    """What a power study plants, simulates and fits. dataset None: the shipped ``<robot>_sim``; simulation:
    overrides of the dataset's recorded settings (beta, lapse, cost_log_sd, correlation_df, euclidean_share; None or
    absent: the dataset's; ``correlation_df="none"``: no correlation variation); claims: further claims to check;
    components and restarts: the mixture's, when the families name ``"mixture"``
    (`metriclearn.evaluation.mixture_recovery`; components None: [full, euclidean])."""

    robot: str = "planar3"
    criterion: str = "naturalness"
    task: str = "contraction"
    planted: str = "ground_truth"
    dataset: Path | None = None
    families: tuple[str, ...] = ("full", "diagonal")
    participants: tuple[int, ...] = (5, 10, 20, 50, 100, 200, 500, 1000)
    questions: tuple[int, ...] = (18, 36, 72, 200)
    replicates: int = 20
    seed: int = 0
    simulation: dict[str, Any] = field(default_factory=dict)
    claims: tuple[str, ...] = ()
    threads: int = 1
    components: tuple[str, ...] | None = None
    restarts: int = 2

    def dataset_path(self) -> Path:
        return self.dataset or Path(str(resources.files("metriclearn.datasets") / f"{self.robot}_sim"))


@dataclass(frozen=True)
class PowerInputs:
    """What a study's options resolve to: the robot, the dataset, the planted metric (d, d) and the simulation
    settings."""

    robot: robots.Robot
    dataset: Path
    planted: torch.Tensor
    simulation: dict[str, Any]

    @classmethod
    def of(cls, options: PowerOptions) -> PowerInputs:
        """MetricLearnError for a dataset of another robot, one without the planted ground truth, a bad planted file."""
        robot = robots.load(options.robot)
        dataset = options.dataset_path()
        metadata = load_dataset(dataset).metadata
        if metadata.get("robot") != robot.name:
            raise MetricLearnError(
                f"--dataset {str(dataset)!r} is for robot {metadata.get('robot')!r}; expected {robot.name!r}"
            )
        if options.planted == "ground_truth":
            planted = _ground_truth(metadata, dataset, options.criterion, options.task)
        else:
            planted = read_matrix(Path(options.planted))
        return cls(
            robot,
            dataset,
            planted,
            recorded_simulation(metadata, options.criterion, options.task, **options.simulation),
        )


@dataclass(frozen=True)
class PowerStudy:
    """A finished study: its table (`recovery_table`'s), its inputs, the claims checked (the paper's that hold for
    the planted metric, then the options') and the paper's claims not checked."""

    table: pd.DataFrame
    inputs: PowerInputs
    claims: list[str]
    unchecked: list[str]

    def text(self, at_questions: int) -> str:
        """The table, the simulation settings with the paper's claims not checked, and the participants needed."""
        with pd.option_context(
            "display.width", 250, "display.max_columns", None, "display.float_format", "{:.4f}".format
        ):
            table = self.table.to_string(index=False)
        return (
            f"{table}\n\nsimulation: {self.inputs.simulation}; paper claims not checked (about the evaluation, or false "
            f"of the planted metric): {self.unchecked or 'none'}\n{participants_needed_text(self.table, at_questions)}"
        )


def read_matrix(path: Path) -> torch.Tensor:
    """A (d, d) matrix from a run's metrics.json (key 'matrix'), a JSON list of rows, a .npy or a text file."""
    try:
        if path.suffix == ".json":
            record = json.loads(path.read_text())
            values = record["matrix"] if isinstance(record, dict) else record
        elif path.suffix == ".npy":
            values = np.load(path, allow_pickle=False)
        else:
            text = path.read_text()
            values = np.loadtxt(path, delimiter="," if "," in text else None, ndmin=2)
        return torch.tensor(np.asarray(values, dtype=np.float64), dtype=torch.float64)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise MetricLearnError(
            f"--planted {str(path)!r}: expected 'ground_truth', a metrics.json with a 'matrix' key, "
            f"a JSON list of rows, a .npy or a text matrix ({type(exc).__name__}: {exc})"
        ) from None


def _ground_truth(metadata: dict[str, Any], dataset: Path, criterion: str, task: str) -> torch.Tensor:
    try:
        return torch.tensor(metadata["ground_truth"]["populations"][criterion][task]["metric"], dtype=torch.float64)
    except (KeyError, TypeError):
        raise MetricLearnError(
            f"{dataset}/metadata.yaml has no ground_truth.populations.{criterion}.{task}.metric; "
            "expected a simulated dataset of that criterion and task, or --planted FILE"
        ) from None


class CellWriter:
    """Appends each finished cell's rows to a table file (power.csv, a recovery's recovery.csv), flushed and fsynced
    (`append_text`), the header with the first; the first cell creates the file where it does not exist."""

    def __init__(self, path: Path):
        self.path, self.first = path, True

    def __call__(self, rows: pd.DataFrame) -> None:
        append_text(self.path, rows.to_csv(index=False, header=self.first))
        self.first = False


def participants_needed_text(table: pd.DataFrame, at: int) -> str:
    """'participants needed' at `at` questions (or the nearest in the grid), by the lower bound and the mean."""
    grid = sorted(set(table["questions"]))
    used = min(grid, key=lambda q: (abs(q - at), q))
    low, mean = (participants_needed(table, used, statistic=s) for s in ("low", "mean"))
    largest = int(table["participants"].max())

    def shown(n: int | None) -> str:
        return f"{n}" if n is not None and not pd.isna(n) else f"not reached (<= {largest})"

    lines = [
        f"participants needed for alignment 0.95 and 0.99 at {used} questions"
        + ("" if used == at else f" (nearest in the grid to {at})")
        + ":",
        f"{'family':<10} {'alignment':>9}  {'2.5% percentile >= it':>22}  {'mean >= it':>12}",
    ]
    for (_, a), (_, b) in zip(low.iterrows(), mean.iterrows()):
        lines.append(
            f"{a['family']:<10} {a['threshold']:>9g}  {shown(a['participants']):>22}  {shown(b['participants']):>12}"
        )
    return "\n".join(lines)


def _settings_record(
    options: PowerOptions, inputs: PowerInputs, claims: list[str], unchecked: list[str], command: str
) -> dict[str, Any]:
    return {
        "command": command,
        "robot": inputs.robot.name,
        "criterion": options.criterion,
        "task": options.task,
        "dataset": str(inputs.dataset),
        "planted": inputs.planted.tolist(),
        "families": list(options.families),
        "components": None if options.components is None else list(options.components),
        "restarts": options.restarts,
        "participants": list(options.participants),
        "questions": list(options.questions),
        "replicates": options.replicates,
        "seed": options.seed,
        "simulation": inputs.simulation,
        "claims": claims,
        "paper_claims_not_checked": unchecked,
    }


def run_power_study(
    options: PowerOptions, out: Path, overwrite: bool = False, command: str = "", progress: bool = True
) -> PowerStudy:
    """Write settings.json (recording `command`) and power.csv into `out`.

    A power.csv already in `out` is a MetricLearnError unless `overwrite`; so is a claim false of the planted metric.
    """
    inputs = PowerInputs.of(options)
    out.mkdir(parents=True, exist_ok=True)
    if (out / TABLE).exists() and not overwrite:
        raise MetricLearnError(f"{out / TABLE} exists; expected a new folder, or --overwrite to replace it")
    claims = planted_claims(inputs.planted, inputs.robot, options.task, options.criterion, options.claims)
    unchecked = [c for c in paper_claims(inputs.robot.name, options.task, options.criterion) if c not in claims]
    record = _settings_record(options, inputs, claims, unchecked, command)
    (out / SETTINGS).write_text(json.dumps(record, indent=2) + "\n")
    (out / TABLE).write_text("")  # an overwritten study's table goes before its first cell is fitted
    table = recovery_table(
        inputs.robot,
        inputs.planted,
        list(options.families),
        list(options.participants),
        list(options.questions),
        options.replicates,
        options.seed,
        task=options.task,
        criterion=options.criterion,
        claims=list(options.claims),
        threads=options.threads,
        progress=progress,
        on_cell=CellWriter(out / TABLE),
        components=options.components,
        restarts=options.restarts,
        **inputs.simulation,
    )
    return PowerStudy(table, inputs, claims, unchecked)
