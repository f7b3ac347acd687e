"""`mesh_clearance`: the exact signed distance between a robot's link meshes and a scene, with FCL.

The robot is its link meshes (`link_meshes.robot_meshes`, the fingers per its state); the scene
is its obstacles (boxes and spheres, `metriclearn.geometry.scene`) and, where `Scene.floor`,
the table under the base: the half-space z <= 0, against every link but the base, which stands
on it; a mesh's signed distance to it is its lowest vertex's height, exactly. Self-collision is checked between the
links of the collision proxy's self pairs (`Robot.proxy`: chain links at least two apart), each chain link with the
links fixed to it (the fingers go with the hand), so the exact check and the proxy count the same self-collisions.

Distances come from FCL (python-fcl): between separate shapes, the exact distance between the
meshes' triangles and the obstacle; in contact, the negative penetration depth: for a mesh and a
box or sphere, the larger of FCL's (its signed distance: a triangle's penetration, GJK/EPA) and the
depth of the deepest vertex inside the obstacle, both at most the true depth; for two meshes, the
largest penetration depth of FCL's triangle contacts. Per configuration the pairs go from the
least lower bound up (bounding spheres of the links), and a pair whose bound is above the least
distance found is not computed: the answer is the minimum over every pair all the same.

>>> import torch
>>> from metriclearn import robots
>>> from metriclearn.geometry.scene import SCENES
>>> arm = robots.load("jaco7")
>>> up = torch.tensor([0.0, 3.14159265358979, 0.0, 3.14159265358979, 0.0, 3.14159265358979, 0.0], dtype=torch.float64)
>>> result = mesh_clearance(arm, up, SCENES["bookshelf"]())
>>> result.distance.shape, round(result.distance.item(), 3), result.pairs   # wrist 1 and the hand, two links apart
(torch.Size([]), 0.063, (('joint_5_link', 'joint_7_link'),))
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from metriclearn.errors import MetricLearnError
from metriclearn.geometry.scene import Box, Scene, Sphere
from metriclearn.robots.link_meshes import LinkMesh, link_transforms, posed_vertices, robot_meshes
from metriclearn.robots.robot import Robot

__all__ = ["MeshClearance", "mesh_clearance", "TABLE", "self_collision_pairs"]

#: The name the table (the base plane of a scene with `floor`) has in `MeshClearance.pairs`.
TABLE = "table"


@dataclass(frozen=True)
class MeshClearance:
    """Per configuration (batch shape (...)), the least signed distance (m, negative: penetration depth) over the
    checked pairs, and that pair: (link, obstacle name, `TABLE` or the other link), flattened row-major."""

    distance: torch.Tensor
    pairs: tuple[tuple[str, str], ...]


def self_collision_pairs(robot: Robot) -> list[tuple[str, str]]:
    """The link pairs that must stay apart: the links of the proxy's self pairs (`robot.proxy.pairs`, chain
    links at least two apart), each chain link with the links fixed to it (the fingers go with the hand)."""
    roots = {link.link: link.link if link.parent is None else None for link in robot.mesh_links}
    for link in robot.mesh_links:  # fixed links belong where their chain link does
        if link.parent is not None:
            roots[link.link] = roots[link.parent]
    frames = robot.frame_names
    proxy = robot.proxy
    chain_pairs = sorted({tuple(sorted((proxy.links[a], proxy.links[b]))) for a, b in proxy.pairs})
    groups = {f: [name for name, root in roots.items() if frames.index(root) == f] for f in set(proxy.links)}
    return [(a, b) for i, j in chain_pairs for a in groups[i] for b in groups[j]]


def _mesh_object(mesh: LinkMesh):
    import fcl

    model = fcl.BVHModel()
    model.beginModel(len(mesh.vertices), len(mesh.faces))
    model.addSubModel(mesh.vertices.numpy(), mesh.faces.numpy())
    model.endModel()
    return fcl.CollisionObject(model)


def _obstacle_object(obstacle: Box | Sphere):
    import fcl

    if isinstance(obstacle, Sphere):
        return fcl.CollisionObject(fcl.Sphere(obstacle.radius), fcl.Transform(np.array(obstacle.center)))
    shape = fcl.Box(*(2.0 * h for h in obstacle.half_extents))
    return fcl.CollisionObject(shape, fcl.Transform(np.array(obstacle.matrix()), np.array(obstacle.center)))


class _Checker:
    """The FCL objects of a robot's meshes and a scene, the pairs to check and their lower bounds."""

    def __init__(self, robot: Robot, scene: Scene):
        import fcl

        self.fcl = fcl
        meshes = robot_meshes(robot)
        self.links = [mesh.link for mesh in meshes]
        self.objects = {mesh.link: _mesh_object(mesh) for mesh in meshes}
        low, high = (torch.stack([getattr(m.vertices, f)(0).values for m in meshes]) for f in ("min", "max"))
        self.centers = (low + high) / 2  # (L, 3) in each link's frame
        self.radii = torch.stack([(m.vertices - c).norm(dim=-1).max() for m, c in zip(meshes, self.centers)])
        self.obstacles = list(scene.obstacles)
        self.obstacle_objects = [_obstacle_object(o) for o in self.obstacles]
        self.scene_pairs = [(i, k) for i in range(len(self.links)) for k in range(len(self.obstacles))]
        #: the links checked against the table (None: no table)
        self.table = [i for i, link in enumerate(self.links) if link != "base_link"] if scene.floor else None
        index = {link: i for i, link in enumerate(self.links)}
        self.self_pairs = [(index[a], index[b]) for a, b in self_collision_pairs(robot)]

    def lower_bounds(self, centers: torch.Tensor) -> torch.Tensor:
        """(N, P) lower bounds of every pair's distance from the links' bounding spheres (world centers (N, L, 3))."""
        bounds = []
        for i, k in self.scene_pairs:
            o = self.obstacles[k]
            surface = (
                (centers[:, i] - centers.new_tensor(o.center)).norm(dim=-1) - o.radius
                if isinstance(o, Sphere)
                else o.signed_distance(centers[:, i])
            )
            bounds.append(surface - self.radii[i])
        for i, j in self.self_pairs:
            bounds.append((centers[:, i] - centers[:, j]).norm(dim=-1) - self.radii[i] - self.radii[j])
        return torch.stack(bounds, dim=-1) if bounds else centers.new_zeros(len(centers), 0)

    def place(self, transforms: dict[str, torch.Tensor], posed: dict[str, torch.Tensor], row: int) -> None:
        for link, obj in self.objects.items():
            t = transforms[link][row]
            obj.setTransform(self.fcl.Transform(t[:3, :3].numpy(), t[:3, 3].numpy()))
        self.vertices = {link: v[row] for link, v in posed.items()}

    def _vertex_depth(self, link: str, obstacle: Box | Sphere) -> float:
        """The depth of the link's deepest vertex inside the obstacle (<= 0 where none is inside)."""
        v = self.vertices[link]
        if isinstance(obstacle, Sphere):
            inside = obstacle.radius - (v - v.new_tensor(obstacle.center)).norm(dim=-1)
        else:
            inside = -obstacle.signed_distance(v)
        return float(inside.max())

    def distance(self, pair: int) -> tuple[float, str, str]:
        """The signed distance of pair `pair` (scene pairs first, then self pairs) as placed."""
        fcl = self.fcl
        if pair < len(self.scene_pairs):
            i, k = self.scene_pairs[pair]
            result = fcl.DistanceResult()
            request = fcl.DistanceRequest(enable_signed_distance=True)
            fcl.distance(self.objects[self.links[i]], self.obstacle_objects[k], request, result)
            distance = result.min_distance
            if distance <= 0:
                distance = min(distance, -self._vertex_depth(self.links[i], self.obstacles[k]))
            return distance, self.links[i], self.obstacles[k].name
        i, j = self.self_pairs[pair - len(self.scene_pairs)]
        a, b = self.objects[self.links[i]], self.objects[self.links[j]]
        result = fcl.DistanceResult()
        fcl.distance(a, b, fcl.DistanceRequest(), result)
        if result.min_distance <= 0:
            contacts = fcl.CollisionResult()
            fcl.collide(a, b, fcl.CollisionRequest(num_max_contacts=100000, enable_contact=True), contacts)
            return -max((c.penetration_depth for c in contacts.contacts), default=0.0), self.links[i], self.links[j]
        return result.min_distance, self.links[i], self.links[j]


def mesh_clearance(robot: Robot, q: torch.Tensor, scene: Scene) -> MeshClearance:
    """The least signed distance between the robot's link meshes and `scene`, and within the robot, for q (..., dof).

    Raises MetricLearnError for a robot without meshes (planar3) or a scene that is not 3-D.
    """
    if not robot.mesh_links:
        raise MetricLearnError(f"mesh_clearance: robot {robot.name!r} has no meshes; expected a robot built with them")
    scene.check(3, "mesh_clearance: scene")
    checker = _Checker(robot, scene)
    flat = robot.validated(q).detach().reshape(-1, robot.dof).cpu()
    transforms = link_transforms(robot, flat)
    posed = posed_vertices(robot, flat)
    frames = torch.stack([transforms[link] for link in checker.links], dim=1)  # (N, L, 4, 4)
    centers = (frames[..., :3, :3] @ checker.centers.unsqueeze(-1)).squeeze(-1) + frames[..., :3, 3]
    bounds = checker.lower_bounds(centers)
    table = _table(checker, posed, len(flat))
    distances, pairs = [], []
    for row in range(len(flat)):
        checker.place(transforms, posed, row)
        best = table[row]
        for pair in bounds[row].argsort().tolist():
            if bounds[row, pair] >= best[0]:
                break
            found = checker.distance(pair)
            best = min(best, found, key=lambda x: x[0])
        distances.append(best[0])
        pairs.append(best[1:])
    return MeshClearance(torch.tensor(distances, dtype=torch.float64).reshape(q.shape[:-1]), tuple(pairs))


def _table(checker: _Checker, posed: dict[str, torch.Tensor], n: int) -> list[tuple[float, str, str]]:
    """Per configuration the table's pair: the lowest vertex's height and its link (+inf without a table)."""
    if checker.table is None or not checker.table:
        return [(float("inf"), "", "")] * n
    links = [checker.links[i] for i in checker.table]
    lowest = torch.stack([posed[link][..., 2].amin(-1) for link in links], dim=-1)  # (N, links)
    height, which = lowest.min(dim=-1)
    return [(h, links[w], TABLE) for h, w in zip(height.tolist(), which.tolist())]
