"""The paper's question generator: a start, an end-effector target and m feasible choices.

Protocol (paper, "Data: Queries"): sample the feasible set of "end effector at the target";
keep the configurations whose elbow stays on the start's side of pi (no flip,
`robots.branch.same_branch`), that respect the joint limits (the wrist's among them) and do not
collide (`metriclearn.constraints.clearance.Clearance` of the robot in the scene); sort them by the wrist
joint and pick m at evenly spaced positions of that order. The feasible set is the analytic
curve for planar3 (`robot.ik_curve` on a dense grid of hand angles) and, for jaco7, IK from many
random seeds, deduplicated. The jaco7 sort key is joint_6 (index 5), the wrist pitch: it
is the limited bending joint nearest the hand, the counterpart of the planar wrist (the wrist
rolls are continuous, so their order would depend on the wrap point).

The scene is the robot's default (`scene.ROBOT_SCENES`: jaco7 table-mounted, its capsules
above the base plane z = 0; planar3 in free space) unless one is given (`scene=`, e.g. the
bookshelf, stored with a dataset in metadata.yaml). A scene with targets (the bookshelf's books)
sets the paper's 7-DOF tasks: an expansion question reaches for one of them (the target is a book
drawn at random), a contraction question brings one closer to the base (the start holds a random
book: IK to it from a random pose; the target is the end effector of another valid pose); the
start band and the target distances (`fits_task`) apply as without. The projection's collision-free goals
(`project(..., collision_free=True, scene=...)`) are judged by the same `Clearance` and
`same_branch`, with the same `margin=` (metres kept clear; default none): a question's choices and a
robot's goal pass or fail by one rule.

>>> from metriclearn import robots
>>> table = generate(robots.load("planar3"), n_contraction=1, n_expansion=1, m=4, seed=0, progress=False)
>>> list(table["task"])
['contraction', 'expansion']
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import pandas as pd
import torch
from tqdm.auto import tqdm

from metriclearn.constraints.clearance import DEFAULT_MARGIN, Clearance
from metriclearn.data.format import questions_frame
from metriclearn.errors import MetricLearnError
from metriclearn.geometry.scene import Scene, robot_scene
from metriclearn.robots import Robot
from metriclearn.robots.branch import same_branch

__all__ = [
    "QuerySettings",
    "QUERY_SETTINGS",
    "SAMPLERS",
    "Question",
    "feasible_set",
    "collision_rule",
    "admissible",
    "spread_choices",
    "valid_pose",
    "target_distances",
    "fits_task",
    "make_question",
    "generate",
]


@dataclass(frozen=True)
class QuerySettings:
    """Per-robot generator settings.

    wrist: the joint index of the sort key (the no-flip elbow is `robots.branch.ELBOWS`').
    sampler: "curve" (planar3's analytic curve) or "ik" (IK from random seeds).
    samples: grid points of the hand angle ("curve") or IK seeds ("ik").
    ik_iterations: IK iteration cap; seeds that have not converged by then are discarded.
    duplicate_tol: two IK solutions closer than this (max wrapped joint difference, rad) are one.
    min_gap: the target is at least this fraction of the reach nearer/farther than the start's end effector.
    reach_margin: targets stay within (1 - reach_margin) * reach of the base.
    start_band: the start's end effector lies within these fractions of the reach from the base.
    contraction_within: contraction targets lie within this fraction of the reach (bring an object close).
    expansion_beyond: expansion targets lie beyond this fraction of the reach (reach for a far object).
    """

    wrist: int
    sampler: str
    samples: int
    ik_iterations: int = 100
    duplicate_tol: float = 1e-3
    min_gap: float = 0.1
    reach_margin: float = 0.05
    start_band: tuple[float, float] = (0.0, 1.0)
    contraction_within: float = 1.0
    expansion_beyond: float = 0.0


QUERY_SETTINGS = {
    "planar3": QuerySettings(
        wrist=2,
        sampler="curve",
        samples=3600,
        start_band=(0.4, 0.95),
        contraction_within=0.6,
        expansion_beyond=0.75,
    ),
    "jaco7": QuerySettings(
        wrist=5,
        sampler="ik",
        samples=256,
        start_band=(0.3, 0.9),
        contraction_within=0.5,
        expansion_beyond=0.65,
    ),
}


@dataclass(frozen=True)
class Question:
    """start (d,), target (workspace_dim,), task label, choices (m, d) sorted by the wrist."""

    start: torch.Tensor
    target: torch.Tensor
    task: str
    choices: torch.Tensor


def _settings(robot: Robot) -> QuerySettings:
    if robot.name not in QUERY_SETTINGS:
        known = sorted(QUERY_SETTINGS)
        raise MetricLearnError(f"no question settings for robot {robot.name!r}; expected one of {known}")
    return QUERY_SETTINGS[robot.name]


def _curve_set(robot: Robot, target: torch.Tensor, settings: QuerySettings, generator: torch.Generator) -> torch.Tensor:
    phi = torch.linspace(-math.pi, math.pi, settings.samples + 1, dtype=torch.float64)[1:]
    q, valid = robot.ik_curve(target, phi)
    return q[valid]


def _ik_set(robot: Robot, target: torch.Tensor, settings: QuerySettings, generator: torch.Generator) -> torch.Tensor:
    seeds = robot.sample(settings.samples, generator)
    q, converged = robot.inverse_kinematics(target.expand(settings.samples, -1), seeds, max_iter=settings.ik_iterations)
    q = robot.wrap(q[converged])
    gap = robot.wrap(q[:, None, :] - q[None, :, :]).abs().amax(-1)
    # A solution is a duplicate when an earlier one lies within the tolerance.
    earlier_twin = (torch.tril(gap < settings.duplicate_tol, diagonal=-1)).any(-1)
    return q[~earlier_twin]


SAMPLERS = {"curve": _curve_set, "ik": _ik_set}


def feasible_set(robot: Robot, target: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
    """Configurations with end_effector(q) = target, within the joint limits: (N, d)."""
    settings = _settings(robot)
    return SAMPLERS[settings.sampler](robot, target, settings, generator or torch.Generator())


def collision_rule(robot: Robot, scene: Scene | None = None, margin: float = DEFAULT_MARGIN) -> Clearance:
    """The robot's collision constraints in `scene` (default: the robot's own, `robot_scene`),
    each keeping `margin` metres (`project`'s `margin=`).

    A rule does not change once built, so one is built per robot object, scene and margin and shared by
    the generator's many checks (a scene of unhashable parts, lists for tuples, gets its own each call).
    """
    scene = robot_scene(robot) if scene is None else scene
    try:
        hash((scene, margin))
    except TypeError:
        return Clearance(robot, scene, margin=margin)
    return _shared_rule(robot, scene, margin)


@lru_cache(maxsize=16)
def _shared_rule(robot: Robot, scene: Scene, margin: float) -> Clearance:
    return Clearance(robot, scene, margin=margin)


def admissible(
    robot: Robot, q_start: torch.Tensor, q: torch.Tensor, scene: Scene | None = None, margin: float = DEFAULT_MARGIN
) -> torch.Tensor:
    """The paper's filters on candidate goals q (..., d) for a start (d,): bool (...).

    The elbow stays on the start's side of pi (`same_branch`), every limited joint is within its
    limits, and q does not collide (`collision_rule`: self-collision, the scene's base plane
    and obstacles, kept `margin` metres away).
    """
    clear = ~collision_rule(robot, scene, margin).collides(q)
    return same_branch(robot, q_start, q) & robot.within_limits(q) & clear


def spread_choices(candidates: torch.Tensor, m: int, wrist: int) -> torch.Tensor:
    """Sort candidates (N, d) by the wrist joint and take m at evenly spaced ranks: (m, d)."""
    order = candidates[:, wrist].argsort(stable=True)
    ranks = torch.linspace(0, candidates.shape[0] - 1, m, dtype=torch.float64).round().long()
    return candidates[order[ranks]]


def make_question(
    robot: Robot,
    q_start: torch.Tensor,
    target: torch.Tensor,
    m: int = 4,
    generator: torch.Generator | None = None,
    scene: Scene | None = None,
    margin: float = DEFAULT_MARGIN,
) -> Question:
    """The question for a given start (d,) and target (workspace_dim,).

    Raises MetricLearnError when fewer than m configurations pass the filters.
    """
    if m < 2:
        raise MetricLearnError(f"m={m!r}; a question needs at least 2 choices")
    candidates = feasible_set(robot, target, generator)
    candidates = candidates[admissible(robot, q_start, candidates, scene, margin)]
    if candidates.shape[0] < m:
        raise MetricLearnError(
            f"target {target.tolist()} from start {q_start.tolist()} leaves {candidates.shape[0]} admissible "
            f"configurations (elbow on the start's side, within limits, collision-free); m={m} are needed"
        )
    choices = spread_choices(candidates, m, _settings(robot).wrist)
    return Question(q_start, target, robot.task(q_start, target), choices)


def valid_pose(
    robot: Robot, q: torch.Tensor, scene: Scene | None = None, margin: float = DEFAULT_MARGIN
) -> torch.Tensor:
    """Whether configurations q (..., d) may be a start or give a target: no collision
    (`collision_rule`, `margin` metres kept): bool (...)."""
    return ~collision_rule(robot, scene, margin).collides(q)


def target_distances(
    settings: QuerySettings, task: str, r_start: float | torch.Tensor, reach: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """The interval of target distances from the base allowed for a start at distance r_start (float or (...)).

    Contraction: nearer than the start by min_gap * reach, within contraction_within * reach;
    expansion: farther by min_gap * reach, beyond expansion_beyond * reach; both within
    (1 - reach_margin) * reach. The interval is empty (low > high) when the start allows none.
    Returns (low, high), tensors of r_start's shape.
    """
    r_start = torch.as_tensor(r_start, dtype=torch.float64)
    gap, top = settings.min_gap * reach, (1 - settings.reach_margin) * reach
    if task == "contraction":
        return torch.zeros_like(r_start), (r_start - gap).clamp(max=min(settings.contraction_within * reach, top))
    return (r_start + gap).clamp(min=settings.expansion_beyond * reach), torch.full_like(r_start, top)


def fits_task(robot: Robot, task: str, q_start: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Whether starts (..., d) and targets (..., workspace_dim) make `task` questions: bool (...).

    The start's end effector lies in the settings' start band and the target's distance from the
    base in `target_distances` (pose validity is `valid_pose`'s).
    """
    settings = _settings(robot)
    q_start, target = robot.validated(q_start, "q_start"), robot.validated(target, "target", robot.workspace_dim)
    r_start, r_target = robot.kinematics.position(q_start).norm(dim=-1), target.norm(dim=-1)
    low_start, high_start = (f * robot.reach for f in settings.start_band)
    low, high = target_distances(settings, task, r_start, robot.reach)
    return (low_start <= r_start) & (r_start <= high_start) & (low <= r_target) & (r_target <= high)


def _books(robot: Robot, scene: Scene | None) -> torch.Tensor | None:
    """The scene's targets (the bookshelf's books) as (B, workspace_dim), or None where it has none."""
    if scene is None or not scene.targets:
        return None
    return torch.tensor(scene.targets, dtype=torch.float64).reshape(len(scene.targets), robot.workspace_dim)


def _draw(
    robot: Robot, task: str, generator: torch.Generator, books: torch.Tensor | None
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None] | None:
    """One draw of (start, target, the pose that gives the target or None): without books, the end effector of another
    random pose; with books, an expansion reaches for a random book (it is the target) and a contraction brings one
    closer (the start holds it: IK to the book from a random pose; None where that does not converge)."""
    start, goal = robot.sample(2, generator)
    if books is None:
        return start, robot.kinematics.position(goal), goal
    book = books[torch.randint(len(books), (), generator=generator)]
    if task == "expansion":
        return start, book, None
    start, converged = robot.inverse_kinematics(book, start, max_iter=_settings(robot).ik_iterations)
    return (robot.wrap(start), robot.kinematics.position(goal), goal) if bool(converged) else None


def _sample_question(
    robot: Robot, task: str, m: int, generator: torch.Generator, max_attempts: int, scene: Scene | None, margin: float
) -> Question:
    """Rejection-sample a start and a target for `task` (`_draw`) and make its question."""
    books = _books(robot, scene)
    for _ in range(max_attempts):
        drawn = _draw(robot, task, generator, books)
        if drawn is None:
            continue
        start, target, goal = drawn
        poses = start if goal is None else torch.stack([start, goal])
        if not bool(valid_pose(robot, poses, scene, margin).all() & fits_task(robot, task, start, target)):
            continue
        try:
            return make_question(robot, start, target, m, generator, scene, margin)
        except MetricLearnError:
            continue  # too few admissible choices for this target: draw another
    raise MetricLearnError(f"{robot.name}: no {task} question with m={m} choices found in {max_attempts} attempts")


def generate(
    robot: Robot,
    n_contraction: int,
    n_expansion: int,
    m: int = 4,
    seed: int = 0,
    max_attempts: int = 1000,
    progress: bool = True,
    scene: Scene | None = None,
    margin: float = DEFAULT_MARGIN,
) -> pd.DataFrame:
    """Questions in the questions.csv schema: ids 0.. with the contraction questions first.

    Deterministic for a seed (one torch.Generator drives every draw). `scene`: what starts,
    targets and choices must stay clear of (default: the robot's own, `robot_scene`), by at
    least `margin` metres.
    """
    if n_contraction < 0 or n_expansion < 0 or n_contraction + n_expansion == 0:
        raise MetricLearnError(
            f"n_contraction={n_contraction}, n_expansion={n_expansion}; expected counts >= 0, at least one question"
        )
    if m < 2:
        raise MetricLearnError(f"m={m!r}; a question needs at least 2 choices")
    generator = torch.Generator().manual_seed(seed)
    tasks = ["contraction"] * n_contraction + ["expansion"] * n_expansion
    questions = [
        _sample_question(robot, task, m, generator, max_attempts, scene, margin)
        for task in tqdm(tasks, desc=f"{robot.name} questions", disable=not progress)
    ]
    targets, starts, choices = (torch.stack([getattr(q, k) for q in questions]) for k in ("target", "start", "choices"))
    return questions_frame(robot.name, robot.joint_names, range(len(questions)), tasks, targets, starts, choices)
