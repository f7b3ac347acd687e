"""jaco7's collision proxy: it contains Kinova's meshes in every gripper state, its points and
contact rows have the derivatives autograd gives, the fit finds a known capsule."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from metriclearn import robots
from metriclearn.constraints.clearance import Clearance
from metriclearn.geometry.capsules import segment_closest
from metriclearn.geometry.scene import SCENES, Scene
from metriclearn.robots.link_meshes import Fingers, posed_vertices, robot_meshes
from metriclearn.robots.proxy_fit import fit_capsule, segment_distances

from checks import assert_close, autograd_jacobian, gen


def chain_link(robot, name: str) -> int:
    """The chain frame a meshed link is fixed to (a finger's: the hand's)."""
    by_name = {link.link: link for link in robot.mesh_links}
    link = by_name[name]
    while link.parent is not None:
        link = by_name[link.parent]
    return robot.frame_names.index(link.link)


@pytest.mark.parametrize("fingers", [state.value for state in Fingers])
def test_every_triangle_of_every_link_lies_in_one_capsule_of_its_link(fingers):
    """Each triangle's three vertices (posed by the meshes' own kinematics) lie in one capsule of
    its link (posed by the proxy's): a capsule is convex, so the whole triangle lies in it."""
    arm = robots.load("jaco7", fingers=fingers)
    proxy = arm.proxy
    q = arm.sample(3, gen(7))
    posed = posed_vertices(arm, q)
    points = Clearance(arm, Scene(())).points(q, jacobian=False).points  # (N, P, 3)
    ends = torch.tensor([(i, j) for i, j, _ in proxy.capsules])
    radii = torch.tensor([r for _, _, r in proxy.capsules], dtype=torch.float64)
    assert len(proxy.capsules) <= 16
    for mesh in robot_meshes(arm):
        mine = torch.tensor([c for c, link in enumerate(proxy.links) if link == chain_link(arm, mesh.link)])
        corners = posed[mesh.link][:, mesh.faces]  # (N, F, 3, 3)
        a, b = points[:, ends[mine, 0]], points[:, ends[mine, 1]]  # (N, C, 3)
        u = b - a
        x = corners[:, :, :, None, :]  # (N, F, 3, 1, 3)
        t = ((x - a[:, None, None]) * u[:, None, None]).sum(-1) / (u * u).sum(-1).clamp_min(1e-300)[:, None, None]
        t = t.clamp(0, 1)
        distance = (x - a[:, None, None] - t[..., None] * u[:, None, None]).norm(dim=-1)  # (N, F, 3, C)
        inside = (distance <= radii[mine] + 1e-12).all(-2).any(-1)  # (N, F)
        assert bool(inside.all()), f"{fingers}: {mesh.link}: {int((~inside).sum())} triangles outside"


def test_the_fingers_change_only_the_hand_capsules():
    none, closed, open_ = (robots.load("jaco7", fingers=s).proxy for s in ("none", "closed", "open"))
    arm = [c for c, link in zip(none.capsules, none.links) if link < 7]
    for proxy in (closed, open_):
        assert [c for c, link in zip(proxy.capsules, proxy.links) if link < 7] == arm
    # The closed fingertips reach 0.20 m past joint 7: a hand capsule reaches that far.
    hand = [(i, j, r) for (i, j, r), link in zip(closed.capsules, closed.links) if link == 7]
    reach = max(-closed.offsets[p][2] + r for i, j, r in hand for p in (i, j))
    assert reach >= 0.20


def test_proxy_points_and_jacobians_match_the_chain_and_autograd(jaco7):
    """The proxy's points against the pytorch-kinematics chain's frames (each offset carried by
    its frame's transform), their Jacobians and curvature against autograd of that."""
    rule = Clearance(jaco7, Scene(()))
    frames, offsets = jaco7.proxy.frame_tensor, jaco7.proxy.offset_tensor

    def reference(x: torch.Tensor) -> torch.Tensor:
        transforms = jaco7.frame_transforms(x)[..., frames, :, :]
        return (transforms[..., :3, :3] @ offsets.unsqueeze(-1)).squeeze(-1) + transforms[..., :3, 3]

    q = jaco7.sample(2, gen(3))
    links = rule.points(q)
    assert_close(links.points, reference(q), atol=1e-14)
    w = torch.randn(3, generator=gen(4), dtype=torch.float64)
    for row in range(len(q)):
        assert_close(links.jacobian[row], autograd_jacobian(reference, q[row]), atol=1e-13)
        for p in (3, 17, 24):
            hessian = torch.autograd.functional.hessian(lambda x, p=p: reference(x)[p] @ w, q[row])
            assert_close(links.curvature(torch.tensor([row]), torch.tensor([p]), w[None])[0], hessian, atol=1e-12)


def test_contact_rows_have_autograds_jacobian(jaco7):
    """Every self, floor and box row of the proxy in the bookshelf: dh/dq against autograd of h
    computed from the chain's own points (segment distances by `segment_closest`, box rows by
    `values_of`'s own value, differentiated through the proxy's points)."""
    rule = Clearance(jaco7, SCENES["bookshelf"]())
    q = jaco7.sample(4, gen(5))
    index = torch.arange(len(rule.names)).expand(len(q), -1)
    h, dh = rule.selected(q, index)
    pairs = [
        (k, i, j)
        for k, (kind, i, j) in enumerate(rule._table[: len(rule.names)].tolist())
        if rule.names[k].startswith("self")
    ]
    caps = jaco7.proxy.capsules
    # each pair's two segments (their end points' indices) and summed radius, one row per self pair
    a0, a1, b0, b1 = (torch.tensor([caps[pair[side]][end] for pair in pairs]) for side in (1, 2) for end in (0, 1))
    radii = torch.tensor([caps[a][2] + caps[b][2] for _, a, b in pairs], dtype=torch.float64)

    def self_rows(x: torch.Tensor) -> torch.Tensor:
        p = rule.points(x[None], jacobian=False).points[0]
        distance, _, _ = segment_closest(p[a0], p[a1], p[b0], p[b1])  # every pair at once: one short graph
        return distance - radii

    def all_rows(x: torch.Tensor) -> torch.Tensor:
        return rule.values_of(x[None], index[:1])[0]

    for row in range(len(q)):
        k = [k for k, _, _ in pairs]
        assert_close(self_rows(q[row]), h[row, k], atol=1e-14)
        assert_close(autograd_jacobian(self_rows, q[row]), dh[row, k], atol=1e-12)
        reference = autograd_jacobian(all_rows, q[row])
        assert_close(reference, dh[row], atol=1e-10)


def test_fit_capsule_finds_a_known_capsule():
    """Points on a capsule's surface (radius 0.05, segment 0.2 long along a tilted axis): the fit
    contains them and is no bigger than that capsule."""
    rng = np.random.default_rng(0)
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    a0, b0, r0 = np.array([0.1, 0.0, 0.0]), np.array([0.1, 0.0, 0.0]) + 0.2 * axis, 0.05
    direction = rng.normal(size=(4000, 3))
    direction -= (direction @ axis)[:, None] * axis
    direction /= np.linalg.norm(direction, axis=-1, keepdims=True)
    points = a0 + rng.uniform(0, 1, 4000)[:, None] * (b0 - a0) + r0 * direction
    caps = rng.normal(size=(2000, 3))
    caps /= np.linalg.norm(caps, axis=-1, keepdims=True)
    caps = np.where((caps @ axis < 0)[:, None], a0 + r0 * caps, b0 + r0 * caps)
    points = np.vstack([points, caps])
    a, b = fit_capsule(points)
    r = segment_distances(points, a, b).max()

    def volume(a, b, r):
        return np.pi * r**2 * np.linalg.norm(b - a) + 4 / 3 * np.pi * r**3

    assert volume(a, b, r) <= volume(a0, b0, r0) * 1.03
    assert abs(r - r0) < 1e-3
