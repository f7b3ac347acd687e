"""The jaco7 bookshelf figure: a start, a book to reach, and the Euclidean and the metric's collision-free goals.

    python scripts/goal_figure.py --out docs/figures/jaco7_bookshelf
    python scripts/goal_figure.py --checkpoint outputs/.../metric.ckpt --out goal   # a trained metric

The metric is a trained checkpoint's (`--checkpoint`) or the paper's population metric of
`--criterion` and `--task`. Of `--candidates` seeded starts clear of the scene, the figure shows
the one whose two goals lie farthest apart (`metriclearn.analysis.bookshelf_goals`). Writes
<out>.png and <out>.pdf (the same bytes on every run) and prints both goals' costs and
clearances. Bad arguments are one stderr line and exit code 2.
"""

from __future__ import annotations

import argparse

from metriclearn import robots
from metriclearn.analysis.bookshelf_goals import bookshelf_goals
from metriclearn.errors import command_line_errors
from metriclearn.geometry.scene import SCENES
from metriclearn.plots import save_figure, scene_figure


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="jaco7_bookshelf", help="path stem of the PNG and PDF")
    parser.add_argument("--checkpoint", help="a trained jaco7 metric (metriclearn-train's checkpoint)")
    parser.add_argument("--criterion", default="naturalness")
    parser.add_argument("--task", default="expansion", choices=["contraction", "expansion"])
    parser.add_argument("--book", type=int, default=4, help="which of the shelf's books (0-5) is the target")
    parser.add_argument("--candidates", type=int, default=64, help="seeded starts to choose the shown one from")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    robot, shelf = robots.load("jaco7"), SCENES["bookshelf"]()
    goals = bookshelf_goals(
        robot, shelf, args.book, args.checkpoint, args.criterion, args.task, args.candidates, args.seed
    )
    title = f"reach for the book: Euclidean (gray) and {goals.label} (orange)"
    figure = scene_figure(robot, shelf, goals.start, goals.target, goals.euclidean, goals.metric, title=title)
    png, pdf = save_figure(figure, args.out)
    for name, q, cost, clearance in zip(
        ("Euclidean", "metric"), (goals.euclidean, goals.metric), goals.costs, goals.clearances
    ):
        print(f"{name}: goal {[round(x, 3) for x in q.tolist()]}, cost {cost:.4f}, clearance {clearance:.4f} m")
    print(f"wrote {png} and {pdf}")


if __name__ == "__main__":
    with command_line_errors():
        main()
