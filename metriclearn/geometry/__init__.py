"""Robot-free geometry: the scenes (spheres and boxes), capsule and box distances, shape broadcasting.

`Scene` (a base plane, spheres and boxes) with its named builders in `SCENES` and the robots'
defaults (`ROBOT_SCENES`, `robot_scene`, `dataset_scene`), the segment and capsule distances
(`metriclearn.geometry.capsules`), the pieces of a box a segment meets
(`metriclearn.geometry.box_pieces`), the kinds of collision inequality
(`metriclearn.geometry.inequality.Inequality`) and `broadcast_shapes`. Nothing here knows a robot:
`metriclearn.robots` builds on it, and the robot-in-scene rule is
`metriclearn.constraints.clearance.Clearance`.

>>> from metriclearn.geometry import SCENES
>>> sorted(SCENES)
['bookshelf', 'table']
"""

from metriclearn.geometry.capsules import capsule_clearances, capsules_collide, segment_closest, segment_distance
from metriclearn.geometry.scene import ROBOT_SCENES, SCENES, Box, Scene, Sphere, dataset_scene, robot_scene
from metriclearn.geometry.shapes import broadcast_shapes

__all__ = [
    "ROBOT_SCENES",
    "SCENES",
    "Box",
    "Scene",
    "Sphere",
    "broadcast_shapes",
    "capsule_clearances",
    "capsules_collide",
    "dataset_scene",
    "robot_scene",
    "segment_closest",
    "segment_distance",
]
