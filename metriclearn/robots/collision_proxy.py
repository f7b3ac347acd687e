"""`CollisionProxy`: the capsules the collision rule measures, fixed in the chain's link frames.

A proxy is a set of points, each fixed in one chain frame (`Robot.frame_names` index) at an
offset in that frame, and capsules between two points of one link with a radius. Its points
and their Jacobians come from `link_points.frame_points` (dp/dq_i = z_i x (p - o_i) for the
joints before the link), so the capsule distances, their Jacobians and curvature
(`metriclearn.constraints.clearance`) are those of the link-point capsules.

jaco7's proxies are fitted to Kinova's meshes, one per gripper state, by
`scripts/fit_collision_proxy.py` (`proxy_fit`), and read from `proxies/jaco7_<fingers>.json`;
every other robot's proxy is its own capsules over `Robot.points` (`from_capsules`).

Self pairs (`pairs`): every two capsules on links at least two apart in the chain (a link's
capsules and its neighbours' share a joint and always touch there; as before, adjacent links
are not checked).

>>> from metriclearn import robots
>>> proxy = robots.load("jaco7", fingers="closed").proxy
>>> len(proxy.capsules) <= 16, proxy.frames[proxy.end_effector_point]
(True, 8)
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import torch

from metriclearn.errors import MetricLearnError

__all__ = ["CollisionProxy", "PROXY_FOLDER", "proxy_file", "load_proxy", "self_pairs"]

#: Where the fitted proxies are (`proxy_file`).
PROXY_FOLDER = Path(__file__).resolve().parent / "proxies"


@dataclass(frozen=True)
class CollisionProxy:
    """Points fixed in chain frames and the capsules between them.

    frames: each point's chain frame (`Robot.frame_names` index); offsets: its position in that
    frame; capsules: (point, point, radius); links: each capsule's chain frame; pairs: the self
    pairs checked (capsule indices); end_effector_point: which point is the end effector's
    frame origin (the projection's task takes its state from the proxy's points).
    """

    frames: tuple[int, ...]
    offsets: tuple[tuple[float, ...], ...]
    capsules: tuple[tuple[int, int, float], ...]
    links: tuple[int, ...]
    pairs: tuple[tuple[int, int], ...]
    end_effector_point: int | None

    @property
    def frame_tensor(self) -> torch.Tensor:
        """frames as a long tensor (P,)."""
        return torch.tensor(self.frames, dtype=torch.long)

    @property
    def offset_tensor(self) -> torch.Tensor:
        """offsets as a float64 tensor (P, k)."""
        return torch.tensor(self.offsets, dtype=torch.float64)

    @classmethod
    def from_capsules(cls, point_frames, capsules, pairs, dim: int, end_effector_point: int | None) -> CollisionProxy:
        """A robot's own capsules over its link points (offsets zero), with its pairs."""
        frames = tuple(int(f) for f in point_frames)
        links = tuple(max(frames[i], frames[j]) for i, j, _ in capsules)
        return cls(
            frames,
            tuple((0.0,) * dim for _ in frames),
            tuple((int(i), int(j), float(r)) for i, j, r in capsules),
            links,
            tuple((int(a), int(b)) for a, b in pairs),
            end_effector_point,
        )


def self_pairs(links) -> tuple[tuple[int, int], ...]:
    """The capsule pairs on links at least two apart in the chain (`links`: each capsule's frame)."""
    return tuple((a, b) for a in range(len(links)) for b in range(a + 1, len(links)) if abs(links[a] - links[b]) >= 2)


def proxy_file(robot: str, fingers: str) -> Path:
    """The fitted proxy of `robot` with `fingers`: proxies/<robot>_<fingers>.json."""
    return PROXY_FOLDER / f"{robot}_{fingers}.json"


def load_proxy(robot: str, fingers: str, frame_names: tuple[str, ...]) -> CollisionProxy:
    """The fitted proxy of `robot` with `fingers`, its links named by `frame_names`; the end
    effector's origin is appended as a point (it carries no capsule)."""
    path = proxy_file(robot, fingers)
    if not path.is_file():
        raise MetricLearnError(f"{robot}: no collision proxy {path}; expected scripts/fit_collision_proxy.py's output")
    data = json.loads(path.read_text())
    try:
        frames = [frame_names.index(p["link"]) for p in data["points"]]
        offsets = [tuple(float(x) for x in p["xyz"]) for p in data["points"]]
        capsules = tuple((int(c["ends"][0]), int(c["ends"][1]), float(c["radius"])) for c in data["capsules"])
    except (KeyError, ValueError, TypeError, IndexError) as exc:
        raise MetricLearnError(
            f"{path}: {exc!r}; expected points [{{link, xyz}}] and capsules [{{ends, radius}}]"
        ) from None
    links = tuple(frames[i] for i, _, _ in capsules)
    frames.append(len(frame_names) - 1)
    offsets.append((0.0, 0.0, 0.0))
    return CollisionProxy(tuple(frames), tuple(offsets), capsules, links, self_pairs(links), len(frames) - 1)
