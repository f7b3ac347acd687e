"""`ProjectOptions`: `project`'s options, each checked when the options are made.

`metriclearn.project(robot, M, q_start, constraint, **options)` takes them as keywords
(`ProjectOptions.of`); inside the solver they travel as one frozen `ProjectOptions`. A value
out of its range raises MetricLearnError naming the option, the value and the expected form.

>>> ProjectOptions(keep=5).keep, ProjectOptions().n_starts
(5, 24)
>>> ProjectOptions(keep=0)
Traceback (most recent call last):
...
metriclearn.errors.MetricLearnError: project(): keep = 0; expected an integer >= 1
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from metriclearn.constraints.clearance import DEFAULT_MARGIN, Clearance, check_margin
from metriclearn.errors import MetricLearnError
from metriclearn.geometry.scene import SCENES, Box, Scene, Sphere, robot_scene
from metriclearn.robots import Robot

__all__ = ["ProjectOptions", "INTEGER_OPTIONS", "POSITIVE_OPTIONS", "FLAG_OPTIONS", "MAX_SEED", "VERIFY"]

#: The integer options and their smallest valid value: fewer than 3 samples per arc cannot
#: bracket a minimum, keep = 0 or n_starts = 0 refine nothing (every answer infeasible).
INTEGER_OPTIONS = {"samples": 3, "keep": 1, "n_starts": 1, "table_starts": 0, "max_iter": 1, "seed": 0, "chunk_size": 1}
#: The largest seed torch.Generator.manual_seed takes.
MAX_SEED = 2**64 - 1
#: The real options that must be finite and positive (radians; NaN would stop nothing).
POSITIVE_OPTIONS = ("tol", "distinct_tol")
#: `verify`'s values: None (no check) or "mesh" (`metriclearn.robots.mesh_clearance`).
VERIFY = (None, "mesh")
#: The options that are True or False.
FLAG_OPTIONS = ("progress", "collision_free", "keep_branch")


@dataclass(frozen=True)
class ProjectOptions:
    """How `project` searches, and the collision constraints it adds.

    Attributes:
        method: "curve" (planar3 with an EndEffectorPosition), "multistart", or "auto" (checked
            against the methods by `methods.choose_method`).
        samples: curve: points per arc (four arcs per problem), at least 3.
        keep: curve: sampled local minima refined per problem, at least 1.
        n_starts: multistart: starts per problem (q_start, reach table, its metric ellipsoid,
            uniform), at least 1.
        table_starts: multistart, position tasks: of those, from the reach table near the target.
        max_iter: SQP iterations per start, at least 1.
        tol: SQP: stop when the step's largest entry is below this (radians), > 0.
        distinct_tol: minima closer than this (max wrapped joint difference) are one, > 0.
        seed: random starts are drawn from torch.Generator().manual_seed(seed), in [0, MAX_SEED].
        chunk_size: problems solved together (memory ~ chunk_size * starts), at least 1.
        progress: a tqdm bar over chunks.
        threads: torch intra-op threads during the call (restored after); None: torch's own setting.
        collision_free: no self-collision, and the robot's default scene (jaco7: its capsules above the table, z >= 0).
        obstacles: metriclearn.geometry.scene.Sphere / Box obstacles in the base frame (a list
            or tuple; kept as a tuple).
        scene: a metriclearn.geometry.scene.Scene (its base plane and obstacles), a name in
            SCENES or its mapping form (kept as the Scene), or None.
        keep_branch: the elbow stays on the start's side of pi (metriclearn.robots.branch).
        margin: the clearance (metres, >= 0) every collision constraint keeps, held contacts
            included: a goal is feasible when it is at least this far from every collision
            (`metriclearn.constraints.clearance.Clearance`; default DEFAULT_MARGIN, none).
        verify: None, or "mesh": each answer's exact clearance between the robot's link meshes and the scene of
            the collision constraints asked for (the robot's default scene where none were), and within the
            robot (`metriclearn.robots.mesh_clearance`), reported as `Projection.mesh_clearance`.

    Integers are Python or NumPy integers, not bools (kept as int); `tol` and `distinct_tol`
    are kept as float.
    """

    method: str = "auto"
    samples: int = 32
    keep: int = 3
    n_starts: int = 24
    table_starts: int = 8
    max_iter: int = 25
    tol: float = 1e-11
    distinct_tol: float = 1e-6
    seed: int = 0
    chunk_size: int = 4096
    progress: bool = False
    threads: int | None = 1
    collision_free: bool = False
    obstacles: Sequence[Sphere | Box] = ()
    scene: Scene | str | Mapping | None = None
    keep_branch: bool = False
    margin: float = DEFAULT_MARGIN
    verify: str | None = None

    def __post_init__(self) -> None:
        for name, lowest in INTEGER_OPTIONS.items():
            self._set(name, _integer(name, getattr(self, name), lowest, MAX_SEED if name == "seed" else None))
        for name in POSITIVE_OPTIONS:
            value = getattr(self, name)
            if not _real(value) or not math.isfinite(value) or value <= 0:
                raise MetricLearnError(f"project(): {name} = {value!r}; expected a finite number > 0")
            self._set(name, float(value))
        for name in FLAG_OPTIONS:
            if not isinstance(getattr(self, name), bool):
                raise MetricLearnError(f"project(): {name} = {getattr(self, name)!r}; expected True or False")
        self._set("obstacles", _obstacles(self.obstacles))
        if self.threads is not None:
            self._set("threads", _integer("threads", self.threads, 1, None, "None (leave torch's setting) or "))
        self._set("scene", _scene(self.scene))
        self._set("margin", check_margin(self.margin, "project()"))
        if self.verify not in VERIFY:
            raise MetricLearnError(f"project(): verify = {self.verify!r}; expected one of {list(VERIFY)}")

    @classmethod
    def of(cls, options: Mapping) -> ProjectOptions:
        """The options from `project`'s keywords; MetricLearnError for a name that is no option.

        >>> ProjectOptions.of({"n_start": 8})  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        metriclearn.errors.MetricLearnError: unknown project() options ['n_start']; expected some of ['chunk_size', ...]
        """
        names = {field.name for field in dataclasses.fields(cls)}
        unknown = sorted(set(options) - names)
        if unknown:
            raise MetricLearnError(f"unknown project() options {unknown}; expected some of {sorted(names)}")
        return cls(**options)

    def replace(self, **changes) -> ProjectOptions:
        """These options with `changes` (checked again)."""
        return dataclasses.replace(self, **changes)

    def constrained_scene(self, robot: Robot) -> Scene | None:
        """The scene the collision constraints keep clear of: the robot's default scene where `collision_free`, with
        `scene`'s and `obstacles`' (None where no collision constraint is asked for)."""
        scene, obstacles = self.scene, self.obstacles
        if not self.collision_free and scene is None and not obstacles:
            return None
        default = robot_scene(robot) if self.collision_free else Scene()
        floor = default.floor or (scene is not None and scene.floor)
        return Scene(default.obstacles + (scene.obstacles if scene else ()) + obstacles, floor)

    def clearance(self, robot: Robot) -> Clearance | None:
        """The collision constraints these options ask for on `robot` (None: none).

        collision_free: the robot's own capsules and its default scene (`scene.ROBOT_SCENES`:
        jaco7 above its table); `scene` and `obstacles` add their base plane and obstacles.
        """
        combined = self.constrained_scene(robot)
        if combined is None:
            return None
        try:
            return Clearance(robot, combined, self_collision=self.collision_free, margin=self.margin)
        except MetricLearnError as exc:
            raise MetricLearnError(f"project(): {exc}") from None

    def _set(self, name: str, value) -> None:
        # The checked value replaces the given one (a NumPy integer becomes an int): frozen after.
        object.__setattr__(self, name, value)


def _integer(name: str, value, lowest: int, highest: int | None, alternative: str = "") -> int:
    within = (
        isinstance(value, numbers.Integral)
        and not isinstance(value, bool)
        and value >= lowest
        and (highest is None or value <= highest)
    )
    if not within:
        expected = f"an integer >= {lowest}" if highest is None else f"an integer in [{lowest}, {highest}]"
        raise MetricLearnError(f"project(): {name} = {value!r}; expected {alternative}{expected}")
    return int(value)


def _real(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _obstacles(obstacles) -> tuple[Sphere | Box, ...]:
    if not isinstance(obstacles, (list, tuple)):
        raise MetricLearnError(
            f"project(): obstacles = {obstacles!r}; expected a list of metriclearn.geometry.scene.Sphere / Box"
        )
    for i, o in enumerate(obstacles):
        if not isinstance(o, (Sphere, Box)):
            raise MetricLearnError(
                f"project(): obstacles[{i}] = {o!r}; expected a metriclearn.geometry.scene.Sphere or Box"
            )
    return tuple(obstacles)


def _scene(scene) -> Scene | None:
    if isinstance(scene, (str, dict)):
        scene = Scene.from_dict(scene, "project(): scene")
    if scene is not None and not isinstance(scene, Scene):
        raise MetricLearnError(
            f"project(): scene = {scene!r}; expected a metriclearn.geometry.scene.Scene, a name in {sorted(SCENES)} or None"
        )
    return scene
