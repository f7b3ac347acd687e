"""The planar arm's C-space solution curve of a position target, with projections onto it from many starts.

The configurations that put planar3's end effector at a target form a curve in (shoulder,
elbow, wrist) (`PlanarArm.ik_curve`, sampled over the hand angle, both elbow branches). It is
drawn in 3-D axes, coloured by arc length, because each of its points is a whole configuration:
any 2-D view lays the two elbow branches and the wrist's sweep over each other, and which start
goes to which part of the curve (the paper's Figs. "Problems-*") is exactly what such a view
hides. The view angles are fixed, so the file's bytes are too. Each start is joined to its
M-nearest solution (`metriclearn.project`) by the segment along which the projection measures
the distance, start + t wrap(solution - start); where that crosses the shoulder's seam at
+-pi (the nearest solution is across the half-turn) it is drawn as two pieces, each on its side
of the seam. The solutions are coloured by their arc
length along the curve, which is traversed branch 0 (elbow < pi) with the hand angle rising,
then branch 1 with it falling, so that arcs meeting where the elbow is straight continue.

>>> import torch
>>> from metriclearn import robots
>>> arm = robots.load("planar3")
>>> s, q = curve_points(arm, torch.tensor([1.0, 0.8], dtype=torch.float64), samples=400)
>>> q.shape[1], bool(s[0] == 0.0), bool((s[1:] >= s[:-1]).all())
(3, True, True)
"""

from __future__ import annotations

import math

import numpy as np
import torch
from matplotlib import colormaps
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.art3d import Line3DCollection

from metriclearn.constraints import EndEffectorPosition
from metriclearn.errors import MetricLearnError
from metriclearn.projection import project
from metriclearn.robots import PlanarArm

__all__ = ["curve_pieces", "curve_points", "seam_segments", "solution_curve_figure"]

#: Consecutive samples farther apart than this (rad, largest joint difference) are not joined:
#: the curve leaves the joint limits, or the shoulder wraps, in between.
_GAP = 0.5


def curve_points(arm: PlanarArm, target: torch.Tensor, samples: int = 2000) -> tuple[torch.Tensor, torch.Tensor]:
    """The valid points of the solution curve of `target` (2,) in traversal order: arc length s (K,), q (K, 3).

    Arc length is accumulated over the joints' wrapped differences between neighbouring samples,
    gaps (a joint limit, the curve's ends) adding nothing.
    """
    if not isinstance(arm, PlanarArm):
        raise MetricLearnError(f"the solution curve is planar3's; got robot {arm.name!r}")
    phi = torch.linspace(-math.pi, math.pi, samples, dtype=torch.float64)
    q, valid = arm.ik_curve(torch.as_tensor(target, dtype=torch.float64), phi)  # (S, 2, 3), (S, 2)
    order_q = torch.cat([q[:, 0], q.flip(0)[:, 1]])
    order_valid = torch.cat([valid[:, 0], valid.flip(0)[:, 1]])
    points = order_q[order_valid]
    if len(points) < 2:
        raise MetricLearnError(
            f"target {torch.as_tensor(target).tolist()} has no solution curve within {arm.name}'s limits"
        )
    step = arm.wrap(points[1:] - points[:-1])
    length = step.norm(dim=-1)
    length = torch.where(step.abs().amax(-1) <= _GAP, length, 0.0)
    return torch.cat([torch.zeros(1, dtype=torch.float64), length.cumsum(0)]), points


def solution_curve_figure(
    arm: PlanarArm,
    target: torch.Tensor,
    M: torch.Tensor,
    starts: torch.Tensor,
    title: str | None = None,
    view: tuple[float, float] = (22.0, -58.0),
) -> Figure:
    """The solution curve of `target` (2,) and the M-projections (M (3, 3)) of `starts` (n, 3), in 3-D C-space axes."""
    target = torch.as_tensor(target, dtype=torch.float64)
    s, points = curve_points(arm, target)
    starts = torch.as_tensor(starts, dtype=torch.float64)
    solved = project(arm, torch.as_tensor(M, dtype=torch.float64), starts, EndEffectorPosition(target))
    # each solution's place on the curve: the arc length of the nearest curve sample
    nearest = arm.wrap(solved.q[:, None, :] - points[None]).norm(dim=-1).argmin(-1)
    position = (s[nearest] / s[-1]).numpy()
    ends = solved.q.numpy()
    colours = colormaps["viridis"]
    figure = Figure(figsize=(6.4, 5.2), layout="constrained")
    ax = figure.add_subplot(projection="3d")
    pieces, middle = curve_pieces(arm, s, points)
    ax.add_collection3d(Line3DCollection(pieces, colors=colours(middle), linewidths=2.5))
    ax.add_collection3d(Line3DCollection(seam_segments(arm, starts, solved.q), colors="0.55", linewidths=0.6))
    start_xyz = starts.numpy()
    ax.scatter(start_xyz[:, 0], start_xyz[:, 1], start_xyz[:, 2], color="black", s=6, depthshade=False, label="starts")
    ax.scatter(
        ends[:, 0],
        ends[:, 1],
        ends[:, 2],
        c=colours(position),
        s=22,
        edgecolors="black",
        linewidths=0.4,
        depthshade=False,
        label="solutions",
    )
    ax.set_xlim(-math.pi, math.pi)  # the shoulder is continuous: its seam at +-pi is the box's side
    ax.set_ylim(float(arm.lower[1]), float(arm.upper[1]))
    ax.set_zlim(float(arm.lower[2]), float(arm.upper[2]))
    names = list(arm.joint_names)
    ax.set_xlabel(f"{names[0]} (rad)")
    ax.set_ylabel(f"{names[1]} (rad)")
    ax.set_zlabel(f"{names[2]} (rad)")
    ax.view_init(elev=view[0], azim=view[1])
    bar = figure.colorbar(ScalarMappable(Normalize(0.0, 1.0), colours), ax=ax, shrink=0.6, pad=0.08)
    bar.set_label("position along the solution curve (arc length / total)")
    ax.legend(loc="upper left", fontsize=7)
    ax.set_title(title if title is not None else f"solutions of target ({target[0]:.2f}, {target[1]:.2f})", fontsize=9)
    return figure


def curve_pieces(arm: PlanarArm, s: torch.Tensor, points: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
    """The curve's drawn pieces (k, 2, 3) between neighbouring samples of `curve_points` (no piece across a gap)
    and each piece's middle as a share of the arc length (k,)."""
    xyz = points.numpy()
    joined = np.abs(arm.wrap(points[1:] - points[:-1]).numpy()).max(-1) <= _GAP
    middle = ((s[:-1] + s[1:]) / 2 / s[-1]).numpy()[joined]
    return np.stack([xyz[:-1], xyz[1:]], axis=1)[joined], middle


def seam_segments(arm: PlanarArm, starts: torch.Tensor, ends: torch.Tensor) -> list[np.ndarray]:
    """The segments start -> start + wrap(end - start) (n of each), cut in two where the shoulder crosses +-pi."""
    delta = arm.wrap(ends - starts)
    continuous = arm.continuous.numpy()
    pieces = []
    for a, b, step in zip(starts.numpy(), (starts + delta).numpy(), delta.numpy()):
        outside = continuous & (np.abs(b) > math.pi)
        if not outside.any():
            pieces.append(np.stack([a, b]))
            continue
        k = int(np.flatnonzero(outside)[0])
        seam = math.copysign(math.pi, b[k])
        cut = a + (seam - a[k]) / step[k] * step
        shift = np.where(np.arange(len(a)) == k, -2 * seam, 0.0)
        pieces += [np.stack([a, cut]), np.stack([cut + shift, b + shift])]
    return pieces
