"""Kinematics demo: `python -m metriclearn.robots [planar3|jaco7]`.

Prints the robot, its limits, the end effector at a random configuration, and a
position-IK solution for that point from another seed.
"""

from __future__ import annotations

import argparse

import torch

from metriclearn import robots


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("robot", nargs="?", default="jaco7", choices=sorted(robots.ROBOTS))
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    robot = robots.load(args.robot)
    generator = torch.Generator().manual_seed(args.seed)
    torch.set_printoptions(precision=6, sci_mode=False)
    print(robot)
    for name, lo, hi, free in zip(robot.joint_names, robot.lower, robot.upper, robot.continuous):
        print(f"  {name:>8}: " + ("continuous" if free else f"[{lo:.4f}, {hi:.4f}] rad"))
    q = robot.sample(1, generator)[0]
    target = robot.end_effector(q)
    print(f"q = {q}\nend effector = {target} (self-collision: {bool(robot.self_collision(q))})")
    seeds = robot.sample(16, generator)
    solutions, converged = robot.inverse_kinematics(target, seeds)
    best = solutions[converged][0] if converged.any() else solutions[0]
    error = float((robot.end_effector(best) - target).norm())
    print(f"IK from another seed: q = {best}  |error| = {error:.2e} m  ({int(converged.sum())}/16 seeds converged)")


if __name__ == "__main__":
    main()
