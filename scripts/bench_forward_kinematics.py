"""Benchmark `Robot.end_effector`'s memory: chunked forward kinematics against one pytorch-kinematics call.

    python scripts/bench_forward_kinematics.py [--robot jaco7] [--configurations 1000000]

Each way runs in a fresh interpreter (so that its peak resident memory is its own): the
configurations are drawn, then their end effectors computed either by `Robot.end_effector`
(`robots.robot.FK_CHUNK` configurations per pytorch-kinematics call, positions kept) or by one
`forward_kinematics_tensor` call over all of them (every frame's 4 x 4 transform, the baseline).
It prints each way's peak memory above the drawn configurations, its time, and the ratios.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

WAYS = {
    "Robot.end_effector (chunked)": "robot.end_effector(q)",
    "one forward_kinematics_tensor call": "robot.chain.forward_kinematics_tensor(q, analytical_grad=False)[-1, :, :3, 3]",
}
PROGRAM = """
import json, resource, sys, time, torch
from metriclearn import robots
torch.set_num_threads(1)
robot = robots.load(sys.argv[1])
q = robot.sample(int(sys.argv[2]), torch.Generator().manual_seed(0))
robot.end_effector(q[:2]); robot.chain  # the chain built before the measurement
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
began = time.perf_counter()
out = {way}
seconds = time.perf_counter() - began
print(json.dumps({{"peak_mb": (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before) / 1024,
                   "seconds": seconds, "checksum": float(out.sum())}}))
"""


def measure(robot: str, n: int, way: str) -> dict:
    result = subprocess.run(
        [sys.executable, "-c", PROGRAM.format(way=way), robot, str(n)], capture_output=True, text=True, check=True
    )
    return json.loads(result.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="jaco7")
    parser.add_argument("--configurations", type=int, default=1_000_000)
    args = parser.parse_args()
    rows = {name: measure(args.robot, args.configurations, way) for name, way in WAYS.items()}
    chunked, whole = rows.values()
    if abs(chunked["checksum"] - whole["checksum"]) > 1e-9 * abs(whole["checksum"]):
        raise SystemExit(f"the two ways disagree: {chunked['checksum']} against {whole['checksum']}")
    print(f"{args.robot}, {args.configurations:,} configurations, 1 torch thread\n")
    print("| way | peak memory above the configurations | seconds |\n|---|---:|---:|")
    for name, row in rows.items():
        print(f"| {name} | {row['peak_mb']:,.0f} MB | {row['seconds']:.2f} |")
    print(
        f"\nchunked / one call: memory {chunked['peak_mb'] / whole['peak_mb']:.3f}x, time "
        f"{chunked['seconds'] / whole['seconds']:.2f}x"
    )


if __name__ == "__main__":
    main()
