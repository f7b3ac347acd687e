"""Fit jaco7's collision proxies to Kinova's meshes, one per gripper state, into metriclearn/robots/proxies/.

    python scripts/fit_collision_proxy.py           # write proxies/jaco7_<fingers>.json
    python scripts/fit_collision_proxy.py --check   # only compare the shipped files with a fresh fit

Deterministic (`metriclearn.robots.proxy_fit`); --check exits with code 1 when a file differs.
"""

from __future__ import annotations

import argparse
import json
import sys

from metriclearn import robots
from metriclearn.robots.collision_proxy import proxy_file
from metriclearn.robots.link_meshes import Fingers
from metriclearn.robots.proxy_fit import proxy_data


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare with the shipped files, write nothing")
    args = parser.parse_args(argv)
    differ = []
    for fingers in Fingers:
        text = json.dumps(proxy_data(robots.load("jaco7", fingers=fingers.value)), indent=1) + "\n"
        path = proxy_file("jaco7", fingers.value)
        if args.check:
            differ += [] if path.is_file() and path.read_text() == text else [path.name]
        else:
            path.write_text(text)
            print(f"{path}: {len(json.loads(text)['capsules'])} capsules")
    if args.check:
        print("shipped proxies match a fresh fit" if not differ else f"differ from a fresh fit: {differ}")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
