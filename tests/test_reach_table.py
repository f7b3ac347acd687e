"""The reach table: neighbour lookup against brute force, and the table starts it gives the solver."""

from __future__ import annotations

import torch

from metriclearn.constraints import EndEffectorPosition, JointValue
from metriclearn.projection.problem import Problem
from metriclearn.projection.reach_table import CELL, ReachTable, reach_table
from metriclearn.projection.seeds import has_table_seeds, table_seeds

from checks import gen


def test_near_finds_exactly_the_rows_within_a_cell(planar3, jaco7):
    for robot in (planar3, jaco7):
        table = ReachTable(robot, size=3000, cell=0.25, seed=1)
        targets = robot.end_effector(robot.sample(20, gen(2)))
        index, valid = table.near(targets, per_cell=3000)  # no cap: every row of the 3^k cells
        # Brute force with pytorch-kinematics' forward kinematics, not the table's own positions.
        distance = (robot.end_effector(table.q)[None] - targets[:, None]).norm(dim=-1)
        for i in range(len(targets)):
            found = set(index[i][valid[i]].tolist())
            assert found == set((distance[i] <= 0.25).nonzero().squeeze(-1).tolist())


def test_a_target_out_of_reach_has_no_rows(jaco7):
    table = ReachTable(jaco7, size=2000, seed=1)
    _, valid = table.near(torch.tensor([[5.0, 0.0, 0.0], [0.3, 0.2, 0.4]], dtype=torch.float64))
    assert not valid[0].any() and valid[1].any()


def test_table_seeds_are_the_cheapest_nearby_configurations(jaco7):
    n, d = 5, jaco7.dof
    axes, _ = torch.linalg.qr(torch.randn(n, d, d, generator=gen(3), dtype=torch.float64))
    metric = axes @ torch.diag_embed(torch.logspace(0, 2, d, dtype=torch.float64).expand(n, d)) @ axes.mT
    q_start = jaco7.sample(n, gen(4))
    target = jaco7.end_effector(jaco7.sample(n, gen(5)))
    problem = Problem.build(jaco7, metric, q_start, EndEffectorPosition(target), torch.Size([n]))
    assert has_table_seeds(problem)
    seeds = table_seeds(problem, 6, gen(6))
    table = reach_table(jaco7)
    distance = (jaco7.end_effector(table.q)[None] - target[:, None]).norm(dim=-1)
    for i in range(n):
        assert ((jaco7.end_effector(seeds[i]) - target[i]).norm(dim=-1) <= CELL + 1e-12).all()

        def cost(q: torch.Tensor, i: int = i) -> torch.Tensor:
            z = jaco7.wrap(q - q_start[i])
            return torch.einsum("...i,ij,...j->...", z, metric[i], z)

        # No table row within the cell is cheaper than the dearest seed, except rows the
        # per-cell cap left unread.
        index, valid = table.near(target[i : i + 1])
        read = cost(table.q[index[0][valid[0]]])
        assert cost(seeds[i]).max() <= read.sort().values[5] + 1e-12
        assert len(read) <= int((distance[i] <= CELL).sum())


def test_out_of_reach_targets_get_uniform_draws_and_other_tasks_no_table(jaco7):
    q_start = jaco7.sample(2, gen(7))
    metric = torch.eye(jaco7.dof, dtype=torch.float64).expand(2, -1, -1)
    far = EndEffectorPosition(torch.tensor([[5.0, 0.0, 0.0], [0.0, 4.0, 1.0]], dtype=torch.float64))
    seeds = table_seeds(Problem.build(jaco7, metric, q_start, far, torch.Size([2])), 4, gen(8))
    assert seeds.shape == (2, 4, 7) and jaco7.within_limits(seeds).all()
    joint = Problem.build(jaco7, metric, q_start, JointValue("joint_2", 2.0), torch.Size([2]))
    assert not has_table_seeds(joint)


def test_a_second_load_of_the_robot_reuses_its_table():
    from metriclearn import robots

    assert reach_table(robots.load("jaco7")) is reach_table(robots.load("jaco7"))
