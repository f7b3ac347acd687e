"""The jaco7 bookshelf figure: a start, a book to reach, and the Euclidean and the metric's collision-free goals.

    python scripts/goal_figure.py --out docs/figures/jaco7_bookshelf
    python scripts/goal_figure.py --checkpoint outputs/.../metric.ckpt --out goal   # a trained metric

The metric is a trained checkpoint's (`--checkpoint`) or the paper's population metric of
`--criterion` and `--task` (`metriclearn.simulation.ground_truth`, as the shipped jaco7 data simulate it).
Both goals are `project(..., collision_free=True, scene=bookshelf)` from the same start; of
`--candidates` seeded starts clear of the scene, the figure shows the one whose two goals lie
farthest apart (largest joint difference), so that the metric's effect is visible. Writes
<out>.png and <out>.pdf (the same bytes on every run) and prints both goals' costs and
clearances.
"""

from __future__ import annotations

import argparse

import torch

import metriclearn
from metriclearn.constraints import EndEffectorPosition
from metriclearn.errors import command_line_errors
from metriclearn.geometry.scene import SCENES
from metriclearn.plots import save_figure, scene_figure
from metriclearn.questions.generator import valid_pose
from metriclearn.simulation import ground_truth
from metriclearn.simulation.simulate import metric_from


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
    robot, shelf = metriclearn.robots.load("jaco7"), SCENES["bookshelf"]()
    if not 0 <= args.book < len(shelf.targets):
        raise metriclearn.MetricLearnError(f"--book {args.book}: expected 0..{len(shelf.targets) - 1}")
    if args.checkpoint:
        metric = metriclearn.load_metric(args.checkpoint).matrix().detach().double()
        label = args.checkpoint
    else:
        per_task = ground_truth.populations("jaco7").get(args.criterion)
        if per_task is None:
            raise metriclearn.MetricLearnError(
                f"--criterion {args.criterion!r}: expected one of {sorted(ground_truth.populations('jaco7'))}"
            )
        metric, label = metric_from(*per_task[args.task]), f"the paper's {args.criterion} {args.task} metric"
    if metric.shape != (robot.dof, robot.dof):
        raise metriclearn.MetricLearnError(
            f"{label}: a {tuple(metric.shape)} metric; expected jaco7's ({robot.dof}, {robot.dof})"
        )
    q = robot.sample(8 * args.candidates, torch.Generator().manual_seed(args.seed))
    starts = q[valid_pose(robot, q, shelf)][: args.candidates]
    target = torch.tensor(shelf.targets[args.book], dtype=torch.float64)
    task = EndEffectorPosition(target)
    euclidean_metric = torch.eye(robot.dof, dtype=torch.float64) / robot.dof**0.5
    goals = [
        metriclearn.project(robot, m, starts, task, collision_free=True, scene=shelf)
        for m in (euclidean_metric, metric)
    ]
    both = goals[0].feasible & goals[1].feasible
    if not both.any():
        raise metriclearn.MetricLearnError(
            f"no start of {len(starts)} has collision-free goals for book {args.book}; try more --candidates"
        )
    apart = torch.where(both, robot.wrap(goals[0].q - goals[1].q).abs().amax(-1), -1.0)
    i = int(apart.argmax())
    figure = scene_figure(
        robot,
        shelf,
        starts[i],
        target,
        goals[0].q[i],
        goals[1].q[i],
        title=f"reach for the book: Euclidean (gray) and {label} (orange)",
    )
    png, pdf = save_figure(figure, args.out)
    for name, goal in zip(("Euclidean", "metric"), goals):
        print(
            f"{name}: goal {[round(x, 3) for x in goal.q[i].tolist()]}, cost {float(goal.cost[i]):.4f}, clearance {float(goal.clearance[i]):.4f} m"
        )
    print(f"wrote {png} and {pdf}")


if __name__ == "__main__":
    with command_line_errors():
        main()
