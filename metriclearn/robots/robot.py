"""`Robot`: a float64 pytorch-kinematics serial chain with the queries the project needs."""

from __future__ import annotations

import copy
import math
from collections.abc import Hashable, Sequence
from functools import cached_property
from typing import TYPE_CHECKING

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.geometry.capsules import capsules_collide
from metriclearn.robots.chain import serial_chain
from metriclearn.robots.collision_proxy import CollisionProxy
from metriclearn.robots.inverse_kinematics import damped_least_squares
from metriclearn.robots.joints import JointSpec
from metriclearn.robots.kinematics import ChainKinematics, PlanarKinematics, kinematics
from metriclearn.robots.link_meshes import Fingers, MeshedLink
from metriclearn.robots.link_points import frame_points
from metriclearn.robots.urdf_writer import serial_chain_urdf

if TYPE_CHECKING:
    import pytorch_kinematics as pk

__all__ = ["Robot", "wrap_angle"]


#: Slack (rad) on a limited joint's limits where a configuration is judged within them: limits are written as decimal
#: text in datasets (`load_dataset`), and a start of `project` may come from one.
LIMIT_TOLERANCE = 1e-9
#: Configurations per pytorch-kinematics forward-kinematics call in `Robot.end_effector` and `Robot.points`.
FK_CHUNK = 16384


def wrap_angle(x: torch.Tensor) -> torch.Tensor:
    """Wrap angles to (-pi, pi]."""
    return math.pi - torch.remainder(math.pi - x, 2 * math.pi)


class Robot:
    """A serial arm of revolute joints about z, its end effector a fixed frame.

    Built from its joint table: `chain` is the float64 pytorch-kinematics `SerialChain` (the
    reference kinematics of `end_effector`, `points` and `jacobian`), `kinematics` the closed-form
    evaluator to second order that the constraints and the projection use, `urdf` the URDF text.

    Args:
        name: registry name.
        joints: the joint table (origins, limits, continuity).
        end_effector: (xyz, rpy) of the fixed end-effector frame in the last joint's frame.
        workspace_dim: 2 for a planar arm (x, y), 3 otherwise.
        capsules: (start point, end point, radius) in `points` indices: the drawings' capsules, and
            the collision proxy where `proxy` is None.
        collision_pairs: pairs of capsule indices that must stay apart (where `proxy` is None).
        point_frames: chain frame indices returned by `points` (drops duplicates).
        mesh_links: the links that carry meshes (`link_meshes`), the chain's and fixed ones; none for a robot
            without meshes.
        fingers: the gripper state the fixed finger links are at (None for a robot without fingers).
        proxy: the capsules the collision rule measures (`collision_proxy`); None: `capsules` over
            `points` with `collision_pairs`.

    >>> from metriclearn import robots
    >>> robot = robots.load("planar3")
    >>> robot.end_effector(torch.tensor([0.0, math.pi, math.pi], dtype=torch.float64))   # straight along x
    tensor([2.4000, 0.0000], dtype=torch.float64)
    """

    def __init__(
        self,
        name: str,
        joints: Sequence[JointSpec],
        end_effector: tuple[tuple[float, float, float], tuple[float, float, float]],
        workspace_dim: int,
        capsules: Sequence[tuple[int, int, float]],
        collision_pairs: Sequence[tuple[int, int]],
        point_frames: Sequence[int],
        mesh_links: Sequence[MeshedLink] = (),
        fingers: Fingers | None = None,
        proxy: CollisionProxy | None = None,
    ):
        self.name = name
        self.joints = tuple(joints)
        self.end_effector_origin = (tuple(map(float, end_effector[0])), tuple(map(float, end_effector[1])))
        self.mesh_links = tuple(mesh_links)
        self.fingers = fingers
        self.urdf = serial_chain_urdf(name, self.joints, self.end_effector_origin, self.mesh_links)
        self.dof = len(joints)
        self.workspace_dim = workspace_dim
        self.joint_names = tuple(spec.name for spec in joints)
        self.lower = torch.tensor([spec.lower for spec in self.joints], dtype=torch.float64)
        self.upper = torch.tensor([spec.upper for spec in self.joints], dtype=torch.float64)
        self.continuous = torch.tensor([spec.continuous for spec in joints])
        self.capsules = tuple(capsules)
        self.collision_pairs = tuple(collision_pairs)
        self.point_frames = torch.tensor(point_frames)
        #: Which of `points` is the end effector (frame dof + 1), None where it is not one of them.
        self.end_effector_point = next((i for i, f in enumerate(point_frames) if f == self.dof + 1), None)
        self.proxy = proxy or CollisionProxy.from_capsules(
            point_frames, self.capsules, self.collision_pairs, workspace_dim, self.end_effector_point
        )
        self._chains: dict[torch.device, pk.SerialChain] = {}
        straight = torch.where(self.continuous, 0.0, (self.lower + self.upper) / 2)
        self.reach = float(self.kinematics(straight).position.norm())
        # Rotations keep lengths: the end effector is never farther from the base than the sum
        # of the chain's translations (planar3: l1 + l2 + l3, its reach exactly).
        self.reach_bound = sum(math.hypot(*spec.xyz) for spec in self.joints) + math.hypot(*self.end_effector_origin[0])

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, dof={self.dof}, joints={self.joint_names})"

    @cached_property
    def key(self) -> Hashable:
        """What the robot is kinematically (name, joint table, end effector, workspace): equal robots share caches."""
        return (type(self).__name__, self.name, self.joints, self.end_effector_origin, self.workspace_dim)

    @cached_property
    def kinematics(self) -> ChainKinematics | PlanarKinematics:
        """The closed-form batched kinematics to second order (`robots.kinematics`), built once per `key`."""
        return kinematics(self)

    # -- input handling -------------------------------------------------------------------
    def validated(self, q: torch.Tensor, what: str = "q", last: int | None = None) -> torch.Tensor:
        """q as a float64 tensor (..., dof) (or (..., last)), or MetricLearnError naming `what`, its dtype or shape."""
        q = torch.as_tensor(q, dtype=torch.float64) if not torch.is_tensor(q) else q
        size = self.dof if last is None else last
        if q.dtype != torch.float64:
            raise MetricLearnError(f"{self.name}: {what} has dtype {q.dtype}; expected torch.float64 (use .double())")
        if q.ndim == 0 or q.shape[-1] != size:
            raise MetricLearnError(
                f"{self.name}: {what} has shape {tuple(q.shape)}; expected (..., {size})"
                + (f" with joints {self.joint_names}" if last is None else "")
            )
        return q

    @cached_property
    def chain(self) -> pk.SerialChain:
        """The float64 pytorch-kinematics `SerialChain` (`robots.chain`), built on first use.

        Built lazily because pytorch-kinematics imports matplotlib's pyplot at import time, and
        loading a robot or projecting goals needs only the closed-form kinematics.
        """
        return serial_chain(self.joints, self.end_effector_origin)

    def _chain_on(self, device: torch.device) -> pk.SerialChain:
        if device not in self._chains:
            self._chains[device] = (
                self.chain if device == torch.device("cpu") else copy.deepcopy(self.chain).to(device=device)
            )
        return self._chains[device]

    @property
    def frame_names(self) -> tuple[str, ...]:
        """The chain's frames in order: base_link, one `<joint>_link` per joint, end_effector."""
        return ("base_link", *(f"{name}_link" for name in self.joint_names), "end_effector")

    def _frame_matrices(self, q: torch.Tensor, frames: torch.Tensor, rows: slice, columns: slice) -> torch.Tensor:
        """Entries [rows, columns] of the 4 x 4 transforms of chain frames `frames` (F,): (..., dof) -> (..., F, r, c).

        pytorch-kinematics builds every frame's 4 x 4 transform of every configuration it is given, so the
        configurations go through it `FK_CHUNK` at a time and only the entries asked for are kept: the memory
        beyond the result is bounded whatever the batch."""
        q = self.validated(q)
        flat = q.reshape(-1, self.dof)
        chain, index = self._chain_on(q.device), frames.to(q.device)
        # Plain autograd (not pk's analytic backward) so higher derivatives and our checks are exact.
        parts = [
            chain.forward_kinematics_tensor(part, analytical_grad=False)[index, :, rows, columns].transpose(0, 1)
            for part in flat.split(FK_CHUNK)
        ]
        entries = torch.cat(parts) if parts else flat.new_zeros(0, len(index), 4, 4)[:, :, rows, columns]
        return entries.reshape(*q.shape[:-1], *entries.shape[1:])

    def _frame_positions(self, q: torch.Tensor, frames: torch.Tensor) -> torch.Tensor:
        """The origins of chain frames `frames` (F,): (..., dof) -> (..., F, workspace_dim)."""
        return self._frame_matrices(q, frames, slice(0, self.workspace_dim), 3)

    def frame_transforms(self, q: torch.Tensor) -> torch.Tensor:
        """Every chain frame's transform in the base frame (`frame_names` order): (..., dof) -> (..., dof + 2, 4, 4)."""
        return self._frame_matrices(q, torch.arange(self.dof + 2), slice(None), slice(None))

    # -- kinematics -----------------------------------------------------------------------
    def end_effector(self, q: torch.Tensor) -> torch.Tensor:
        """End-effector position: (..., dof) -> (..., workspace_dim)."""
        return self._frame_positions(q, torch.tensor([-1]))[..., 0, :]

    def points(self, q: torch.Tensor) -> torch.Tensor:
        """Joint and link points in chain order, base first, end effector last: (..., P, workspace_dim)."""
        return self._frame_positions(q, self.point_frames)

    def jacobian(self, q: torch.Tensor) -> torch.Tensor:
        """Position Jacobian d end_effector / d q: (..., workspace_dim, dof)."""
        q = self.validated(q)
        jac = self._chain_on(q.device).jacobian_tensor(q.reshape(-1, self.dof))
        return jac[:, : self.workspace_dim].reshape(*q.shape[:-1], self.workspace_dim, self.dof)

    # -- joint space ----------------------------------------------------------------------
    def wrap(self, dq: torch.Tensor) -> torch.Tensor:
        """Wrap the continuous joints' entries of a difference to (-pi, pi]."""
        dq = self.validated(dq, "dq")
        return torch.where(self.continuous.to(dq.device), wrap_angle(dq), dq)

    def within_limits(self, q: torch.Tensor, tol: float = 0.0) -> torch.Tensor:
        """Whether every limited joint lies in [lower - tol, upper + tol]: bool (...)."""
        q = self.validated(q)
        lower, upper, free = (x.to(q.device) for x in (self.lower, self.upper, self.continuous))
        return (free | ((q >= lower - tol) & (q <= upper + tol))).all(-1)

    def sample(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """n configurations drawn uniformly within the limits (continuous joints in (-pi, pi)): (n, dof)."""
        u = torch.rand(n, self.dof, generator=generator, dtype=torch.float64)
        return self.lower + u * (self.upper - self.lower)

    # -- task-space queries ---------------------------------------------------------------
    def self_collision(self, q: torch.Tensor) -> torch.Tensor:
        """Whether any self pair of the collision proxy overlaps (`proxy`, `CollisionProxy.pairs`): bool (...)."""
        q = self.validated(q)
        proxy = self.proxy
        points = frame_points(self, q, proxy.frame_tensor, proxy.offset_tensor, jacobian=False).points
        return capsules_collide(points, proxy.capsules, proxy.pairs)

    def is_contraction(self, q_start: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """Whether the start's end effector is farther from the base than the target: bool (...). The closed-form
        kinematics (not the pytorch-kinematics chain, which imports matplotlib), so that validating a dataset does
        not load plotting."""
        target = self.validated(target, "target", self.workspace_dim)
        return self.kinematics(self.validated(q_start)).position.norm(dim=-1) > target.norm(dim=-1)

    def task(self, q_start: torch.Tensor, target: torch.Tensor) -> str | list[str]:
        """ "contraction" or "expansion" (a list of them for batched input)."""
        contraction = self.is_contraction(q_start, target)
        labels = ["contraction" if c else "expansion" for c in contraction.reshape(-1).tolist()]
        return labels[0] if contraction.ndim == 0 else labels

    def inverse_kinematics(
        self, target: torch.Tensor, q0: torch.Tensor, max_iter: int = 200, tol: float = 1e-12
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Position IK from seeds, within the joint limits.

        Args:
            target: (..., workspace_dim) end-effector positions.
            q0: (..., dof) seeds, broadcast against target.
        Returns:
            q (..., dof) and converged (...) — whether |end_effector(q) - target| <= tol.
        """
        target = self.validated(target, "target", self.workspace_dim)
        q0 = self.validated(q0, "q0")
        return damped_least_squares(self, target, q0, max_iter, tol)
