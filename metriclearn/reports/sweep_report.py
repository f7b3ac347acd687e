"""One offline HTML report of a `metriclearn-train -m` / `metriclearn-evaluate -m` sweep, beside the paper's numbers.

The page (`metriclearn.reports.html_report`: images as data URIs, inline style, no script, no link
outside itself) holds, from the sweep's job folders (`metriclearn.reports.sweep_summary`):

- per robot, the sweep's KL table (Tables I/II; training and, from cv jobs, held-out columns)
  with the paper's Euclidean and learned KL (`metriclearn.simulation.paper_tables`) as the last columns;
- per robot, every run's log-likelihood per answer, with the mixtures' BIC, weights, betas and
  agreement with the recorded groups (`metriclearn.reports.likelihood_table`), and each mixture
  run's component tiles (`component_grid`);
- the tiles of every learned single metric in the sweep (`metric_grid`; a conditional cv job's mean M
  over the questions' starts, then its M at the reference starts);
- example solutions: for the first N learned single metrics, the first 3 questions of their (criterion,
  task) in their dataset, learned vs Euclidean vs the participants' favourite (`examples_figure`; a
  conditional training run's checkpoint solves each question with the M of its start, its tiles at
  the first question's start; a conditional cv job, which keeps only its mean M, is left out);
- the KL bars with their intervals (`metriclearn.reports.kl_intervals`: bootstrap and cv jobs), or a
  line saying the sweep has none;
- with an effects folder: its ``effects.csv`` (robot, metric, task, then quantities, with
  ``<name>_lo``/``<name>_hi`` interval columns) and ``claims.csv`` (claim, paper, measurement,
  verdict), every column, as `metriclearn.analysis.effect_tables` writes them, and its
  ``conditional_tiles.png`` where there is one (a conditional checkpoint's M at a few starts);
- every job with a problem (stale, damaged, not converged), with the problem.

A missing sweep directory, one with no jobs, a job without a readable metrics.json, a missing or
malformed effects.csv or claims.csv: a MetricLearnError naming the path and the expected form.
``scripts/report.py`` is its command line.

>>> cells = pd.DataFrame({"criterion": ["closeness"], "task": ["contraction"], "full": ["1.2613"]})
>>> with_paper_columns("planar3", cells).iloc[0].tolist()
['closeness', 'contraction', '1.2613', '13.2242', '2.1411']
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import pandas as pd
import torch

from metriclearn import robots
from metriclearn.analysis.effect_tables import TILES
from metriclearn.analysis.solution_examples import question_solutions
from metriclearn.data import PreferenceDataset, load_dataset
from metriclearn.errors import MetricLearnError
from metriclearn.learning.checkpoint import load_metric
from metriclearn.learning.run_directory import CHECKPOINT_FILE
from metriclearn.plots import component_grid, examples_figure, kl_bars_figure, metric_grid, png_bytes
from metriclearn.reports.html_report import HtmlReport
from metriclearn.reports.kl_intervals import learned_matrices, start_matrices, sweep_bars
from metriclearn.reports.likelihood_table import likelihood_tables
from metriclearn.reports.sweep_summary import Job, column_label, formatted_cells, kl_tables, load_jobs, records_frame
from metriclearn.simulation.paper_tables import PAPER_FAMILY, PAPER_KL

__all__ = ["CLAIMS_COLUMNS", "EFFECTS_KEYS", "build_report", "effects_tables", "with_paper_columns", "write_report"]

EFFECTS_KEYS = ("robot", "metric", "task")
CLAIMS_COLUMNS = ("claim", "paper", "measurement", "verdict")
EXAMPLE_QUESTIONS = 3


def _read_csv(path: Path, expected: str) -> pd.DataFrame:
    try:
        frame = pd.read_csv(path)
    except (OSError, ValueError) as exc:
        raise MetricLearnError(f"{path}: expected {expected} ({exc})") from None
    if frame.empty:
        raise MetricLearnError(f"{path} has no rows; expected {expected}")
    return frame


def effects_tables(folder: str | Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    """`folder`/effects.csv and `folder`/claims.csv, checked: the Section III table and its claims."""
    folder = Path(folder)
    expected = (
        "a CSV with the columns robot, metric, task (and descriptors such as family, draws), then quantities "
        "(with <name>_lo, <name>_hi intervals), as scripts/metric_effects.py writes it"
    )
    effects = _read_csv(folder / "effects.csv", expected)
    if any(key not in effects.columns for key in EFFECTS_KEYS) or len(effects.columns) <= len(EFFECTS_KEYS):
        raise MetricLearnError(f"{folder / 'effects.csv'} has the columns {list(effects.columns)}; expected {expected}")
    orphans = [c for c in effects.columns if c.endswith(("_lo", "_hi")) and c[:-3] not in effects.columns]
    if orphans:
        raise MetricLearnError(
            f"{folder / 'effects.csv'}: interval columns {orphans} without their quantity; expected {expected}"
        )
    claims = _read_csv(folder / "claims.csv", f"a CSV with the columns {', '.join(CLAIMS_COLUMNS)}")
    missing = [c for c in CLAIMS_COLUMNS if c not in claims.columns]
    if missing:
        raise MetricLearnError(
            f"{folder / 'claims.csv'} lacks the columns {missing}; expected a CSV with the columns "
            f"{', '.join(CLAIMS_COLUMNS)}"
        )
    return effects, claims


def with_paper_columns(robot: str, cells: pd.DataFrame) -> pd.DataFrame:
    """`formatted_cells` of a robot's table with the paper's Euclidean and learned KL appended (n/a where it has none)."""
    paper = PAPER_KL.get(robot, {})
    values = [paper.get(c, {}).get(t) for c, t in zip(cells["criterion"], cells["task"])]
    family = PAPER_FAMILY.get(robot, "learned")
    return cells.assign(
        **{
            "paper Euclidean": [f"{v[0]:.4f}" if v else "n/a" for v in values],
            f"paper {family}": [f"{v[1]:.4f}" if v else "n/a" for v in values],
        }
    )


def _kl_section(page: HtmlReport, records: pd.DataFrame) -> None:
    page.section("KL tables beside the paper's")
    page.paragraph(
        "Summed KL divergence over the questions of each (criterion, task): the sweep's Euclidean metric and "
        "learned families (training; held-out columns from cv jobs), then the paper's Tables I/II "
        "(23 and 20 participants; learned full for planar3, diagonal for jaco7). * not converged."
    )
    tables = kl_tables(records) if len(records) else {}
    for robot, table in tables.items():
        unconverged = records[(records.robot == robot) & ~records.converged.astype(bool)]
        marked = set(zip(unconverged.criterion, unconverged.task, unconverged.column))
        page.table(with_paper_columns(robot, formatted_cells(table, marked)), caption=robot)
    if not tables:
        page.paragraph("No job of the sweep has a KL table (bootstrap or recovery evaluations only).", note=True)


def _likelihood_section(page: HtmlReport, jobs: Sequence[Job]) -> None:
    page.section("Log-likelihood per answer and mixtures")
    page.paragraph(
        "The log-likelihood of each run's training answers per answer, in nats (higher fits better; chance is "
        "-log m): a single model with its own scale (beta = 1 for the paper's normalization), a mixture's marginal "
        "likelihood, with its BIC, weights and betas (a single model: weight 1, beta = ||M||_F) and, where the "
        "dataset records the groups, how its classes agree with them."
    )
    tables = likelihood_tables(jobs)
    for robot, table in tables.items():
        page.table(table, caption=f"{robot}: log-likelihood per answer", digits=4)
    if not tables:
        page.paragraph("No run of the sweep records a log-likelihood per answer.", note=True)
    for job in jobs:
        r = job.record
        if job.tabled and r["metric"] == "mixture":
            name = f"{r['robot']} {r['criterion']} {r['task'] or 'both'} {column_label(r)}"
            page.image(
                png_bytes(component_grid(r["components"], r["joint_names"]), dpi=80),
                f"{name} ({job.folder.name}): each component's tiles, weight and beta",
            )


def _metrics_section(page: HtmlReport, jobs: Sequence[Job]) -> None:
    page.section("Learned metrics")
    page.paragraph(
        "Joint costs on the diagonal (blue, darker = more expensive), correlations off it (green positive, "
        "red negative); Euclidean runs have nothing learned and are left out.",
        note=True,
    )
    matrices = learned_matrices(jobs)
    for robot, found in matrices.items():
        page.image(
            png_bytes(metric_grid([(title, m) for title, m, _ in found], found[0][2]), dpi=80),
            f"{robot}: learned metrics",
        )
    if not matrices:
        page.paragraph("No learned metric in the sweep.", note=True)
    for title, tiles, joint_names in start_matrices(jobs):
        page.image(
            png_bytes(metric_grid(tiles, joint_names, columns=len(tiles)), dpi=80),
            f"{title}: the conditional metric M(q_s) at the reference starts (above: its mean over the questions' starts)",
        )


def _example(page: HtmlReport, job: Job, data) -> None:
    """The first questions of the job's (criterion, task), solved with its learned metric and the Euclidean one."""
    r = job.record
    robot = robots.load(r["robot"])
    if r["metric"] == "conditional":  # a training run's checkpoint: each question solved with the M of its start
        metric = load_metric(job.folder / r.get("checkpoint", CHECKPOINT_FILE))
        solutions = question_solutions(
            robot, PreferenceDataset(data, r["criterion"], r["task"]), metric, EXAMPLE_QUESTIONS
        )
        M = metric.matrix(solutions.starts[0]).detach()  # the tiles: M at the first question's start
    else:
        [(_, matrix, _)] = learned_matrices([job])[r["robot"]]  # metrics.json's, or a cv job's cv.json's
        M = torch.tensor(matrix, dtype=torch.float64)
        solutions = question_solutions(robot, PreferenceDataset(data, r["criterion"], r["task"]), M, EXAMPLE_QUESTIONS)
    name = f"{r['robot']} {r['criterion']} {r['task'] or 'both'} {column_label(r)}"
    page.image(
        png_bytes(examples_figure(robot, solutions, M, title=name), dpi=90),
        f"{name} ({job.folder.name}): start black, learned orange, Euclidean gray, favourite dashed blue, target red",
    )


def _examples_section(page: HtmlReport, jobs: Sequence[Job], count: int) -> None:
    page.section("Example solutions")
    candidates = [job for job in jobs if job.tabled and job.record["metric"] not in ("euclidean", "mixture")]
    # a conditional cv job has no checkpoint, only its mean M: its examples would not be its metric's
    candidates = [j for j in candidates if not (j.record["metric"] == "conditional" and j.record.get("evaluation"))]
    if not candidates:
        page.paragraph("No learned metric in the sweep, so no example solutions.", note=True)
    datasets = {}
    for job in candidates[:count]:
        path = Path(job.record["dataset"])
        if path not in datasets:
            datasets[path] = load_dataset(path) if path.is_dir() else None
        if datasets[path] is None:
            page.paragraph(
                f"{job.folder}: its dataset {str(path)!r} is not on this machine; no example solutions.", note=True
            )
        else:
            _example(page, job, datasets[path])
    if len(candidates) > count:
        page.paragraph(
            f"The first {count} of the sweep's {len(candidates)} learned metrics are shown (--examples N for more).",
            note=True,
        )


def _bars_section(page: HtmlReport, jobs: Sequence[Job]) -> None:
    page.section("KL bars")
    bars, notes = sweep_bars(jobs)
    if bars.empty:
        page.paragraph("No KL to draw (no training or cv job).", note=True)
        return
    page.image(
        png_bytes(kl_bars_figure(bars), dpi=100), "summed KL per cell; hatched: the paper's; bars: 95% intervals"
    )
    intervals = bars["lower"].notna().any()
    page.paragraph("Intervals:" if intervals else "Intervals: none (the sweep has no cv or bootstrap jobs).", note=True)
    page.items(notes)


def _jobs_section(page: HtmlReport, jobs: Sequence[Job], tabled: int) -> None:
    page.section("Jobs")
    flagged = [job for job in jobs if job.problems]
    page.paragraph(f"{len(jobs)} jobs found, {tabled} in the tables, {len(flagged)} with problems.")
    page.items(
        f"{job.folder}: {'; '.join(job.problems)}{'' if job.tabled else ' (not in the tables)'}" for job in flagged
    )


def _readable_jobs(sweep_dir: Path) -> list[Job]:
    """The sweep's jobs; a MetricLearnError for the first without a readable metrics.json."""
    jobs = load_jobs(sweep_dir)
    unreadable = [job for job in jobs if job.record is None]
    if unreadable:
        job = unreadable[0]
        raise MetricLearnError(
            f"job {str(job.folder)!r} has no readable metrics.json ({'; '.join(job.problems)}); expected "
            "every job of the sweep finished, with the metrics.json that metriclearn-train or metriclearn-evaluate writes"
        )
    return jobs


def build_report(sweep_dir: str | Path, effects_dir: str | Path | None = None, examples: int = 4) -> str:
    """The report's HTML text (see the module docstring); `examples` learned metrics get example solutions."""
    sweep_dir = Path(sweep_dir)
    jobs = _readable_jobs(sweep_dir)
    effects = effects_tables(effects_dir) if effects_dir is not None else None
    page = HtmlReport(f"metriclearn report: {sweep_dir}")
    records = records_frame(jobs)
    _kl_section(page, records)
    _likelihood_section(page, jobs)
    _metrics_section(page, jobs)
    _examples_section(page, jobs, examples)
    _bars_section(page, jobs)
    if effects is not None:
        page.section("Section III effects")
        page.table(effects[0], caption=f"{effects_dir}/effects.csv")
        page.table(effects[1], caption=f"{effects_dir}/claims.csv")
        tiles = Path(effects_dir) / TILES
        if tiles.is_file():
            page.image(
                tiles.read_bytes(),
                f"{tiles}: each conditional checkpoint's M at a few starts, a row per checkpoint in effects.json's order",
            )
    _jobs_section(page, jobs, len(records))
    return page.render()


def write_report(
    sweep_dir: str | Path, out: str | Path, effects_dir: str | Path | None = None, examples: int = 4
) -> str:
    """`build_report`'s text, written (UTF-8) to `out`, its folder created; returns the text."""
    text = build_report(sweep_dir, effects_dir, examples)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text, encoding="utf-8")
    return text
