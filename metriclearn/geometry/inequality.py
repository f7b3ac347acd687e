"""`Inequality`: the kinds of a robot's collision inequalities h_k(q) >= 0 and of the pieces a contact holds.

`metriclearn.constraints.clearance.Clearance` numbers its inequalities in a table of rows
(kind, first, second); the first four kinds are its K inequalities, the last two the smooth
pieces of the capsule-box ones (`box_pieces`), which only the collision-free contacts hold.

>>> Inequality.BOX, int(Inequality.BOX_EDGE)
(<Inequality.BOX: 3>, 5)
"""

from __future__ import annotations

from enum import IntEnum

__all__ = ["Inequality"]


class Inequality(IntEnum):
    """A row's kind, with what its (first, second) entries are."""

    #: a non-adjacent capsule pair of the robot: (capsule, capsule)
    SELF = 0
    #: a capsule end's surface height above the base plane: (point, 0)
    FLOOR = 1
    #: a capsule and a sphere: (sphere, capsule)
    SPHERE = 2
    #: a capsule and a box: (box, capsule)
    BOX = 3
    #: a capsule end and a box: (box, 2 * capsule + end)
    BOX_END = 4
    #: a capsule and one edge (3-D) or corner (2-D) of a box: (box, capsule * F + edge)
    BOX_EDGE = 5
