"""Per-robot caches keyed by what a robot is (`Robot.key`), not by the object.

The closed-form kinematics, the subchain IKs and the projection's reach table are built once
per robot definition: a second `robots.load("jaco7")` shares what the first built.

>>> from metriclearn import robots
>>> sizes = RobotCache(lambda robot: robot.dof)
>>> sizes(robots.load("jaco7")), len(sizes._entries)
(7, 1)
>>> sizes(robots.load("jaco7")), len(sizes._entries)
(7, 1)
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import TYPE_CHECKING, Generic, TypeVar

if TYPE_CHECKING:
    from metriclearn.robots.robot import Robot

__all__ = ["RobotCache"]

T = TypeVar("T")


class RobotCache(Generic[T]):
    """`build(robot)`, memoised on `robot.key`, keeping the `size` most recently used robots."""

    def __init__(self, build: Callable[[Robot], T], size: int = 8):
        self.build, self.size = build, size
        self._entries: OrderedDict[Hashable, T] = OrderedDict()

    def __call__(self, robot: Robot) -> T:
        key = robot.key
        if key in self._entries:
            self._entries.move_to_end(key)
            return self._entries[key]
        value = self._entries[key] = self.build(robot)
        if len(self._entries) > self.size:
            self._entries.popitem(last=False)
        return value
