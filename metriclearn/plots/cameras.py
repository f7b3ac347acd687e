"""Cameras for the rendered pictures of a 3-D arm: a pinhole at `eye` looking at `look_at`, and named presets.

A `Camera` is a perspective (pinhole) camera in the robot's base frame (metres): it stands at
`eye`, looks at `look_at`, keeps `up` pointing up in the picture and sees `fovy` degrees from
the picture's bottom edge to its top (square pixels; a wider picture sees more sideways). Its
`frame()` is the rotation whose columns are the picture's right, up and backward directions in
the base frame, so that a point p lies at camera coordinates c = R^T (p - eye), in front of the
camera where c_z < 0, and at pixel (column, row) = (W/2 + f c_x / -c_z, H/2 - f c_y / -c_z)
with f = (H/2) / tan(fovy/2), rows counted from the top.

`CAMERAS` names the presets for jaco7 in its scenes (the table, the bookshelf in front of it at
x = 0.6 to 0.97 m, open towards the robot): ``front``, the default, stands behind the robot's
left shoulder and above it, looking past the arm into the shelf's compartments, so that the
shoulder's yaw, the elbow's bend and the hand at the books are seen with depth (the shadows on
the table and the boards); ``right`` stands behind its right shoulder, lower, so that a wrist the
arm hides from one side shows from the other.

>>> CAMERAS["front"].frame().round(3)[:, 0]  # the picture's right, in the base frame
array([ 0.734, -0.679,  0.   ])
>>> camera("top")
Traceback (most recent call last):
...
metriclearn.errors.MetricLearnError: unknown camera 'top'; expected one of ['front', 'right']
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from metriclearn.errors import MetricLearnError

__all__ = ["CAMERAS", "DEFAULT_CAMERA", "Camera", "camera"]


@dataclass(frozen=True)
class Camera:
    """A pinhole camera at `eye` looking at `look_at` (base frame, metres), `up` upward, `fovy` degrees vertically."""

    eye: tuple[float, float, float]
    look_at: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    fovy: float = 45.0

    def __post_init__(self) -> None:
        backward = np.subtract(self.eye, self.look_at, dtype=np.float64)
        if not 0.0 < self.fovy < 180.0 or np.linalg.norm(backward) == 0.0:
            raise MetricLearnError(
                f"Camera(eye={self.eye}, look_at={self.look_at}, fovy={self.fovy}): expected eye != look_at and "
                "0 < fovy < 180 degrees"
            )
        if np.linalg.norm(np.cross(self.up, backward)) < 1e-9 * np.linalg.norm(backward):
            raise MetricLearnError(
                f"Camera(eye={self.eye}, look_at={self.look_at}, up={self.up}): the view direction is parallel to "
                "`up`; expected an up direction across the view"
            )

    def frame(self) -> np.ndarray:
        """(3, 3) rotation from camera to base frame: columns the picture's right, up and backward directions."""
        backward = np.subtract(self.eye, self.look_at, dtype=np.float64)
        backward /= np.linalg.norm(backward)
        right = np.cross(np.asarray(self.up, dtype=np.float64), backward)
        right /= np.linalg.norm(right)
        return np.column_stack([right, np.cross(backward, right), backward])


#: The presets for jaco7 (module docstring); `DEFAULT_CAMERA` is the survey's and the figures' first view.
CAMERAS: dict[str, Camera] = {
    "front": Camera(eye=(-0.95, -1.35, 1.3), look_at=(0.3, 0.0, 0.38), fovy=45.0),
    "right": Camera(eye=(-1.1, 1.25, 0.85), look_at=(0.3, 0.0, 0.38), fovy=45.0),
}
DEFAULT_CAMERA = "front"


def camera(name: str) -> Camera:
    """The preset `name` of `CAMERAS`; MetricLearnError names the presets for any other name."""
    if name not in CAMERAS:
        raise MetricLearnError(f"unknown camera {name!r}; expected one of {sorted(CAMERAS)}")
    return CAMERAS[name]
