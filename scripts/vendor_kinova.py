"""Derive Kinova's j2s7s300 meshes from kinova-ros into metriclearn/robots/meshes/jaco7/, simplified within 1 mm.

    python scripts/vendor_kinova.py --source PATH   # PATH: a git directory or checkout of kinova-ros (pinned commit)
    python scripts/vendor_kinova.py --check         # only verify the vendored files against SOURCE.json

Needs git, fast-simplification (`pip install -e .[vendor]`) and python-fcl; what is derived and
recorded: `metriclearn.robots.kinova_files`. --check exits with code 1 when a file differs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from metriclearn.robots.kinova_files import MESH_FOLDER, check, vendor


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--source", type=Path, help="a git directory or checkout of kinova-ros")
    group.add_argument("--check", action="store_true", help="verify the vendored files, derive nothing")
    args = parser.parse_args(argv)
    if args.check:
        bad = check(MESH_FOLDER)
        print("vendored Kinova meshes match SOURCE.json" if not bad else f"differ from SOURCE.json: {bad}")
        return 1 if bad else 0
    record = vendor(args.source, MESH_FOLDER)
    for name, entry in record["files"].items():
        print(f"{name}: {entry['source_triangles']} -> {entry['triangles']} triangles, {entry['hausdorff_m']:.6f} m")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
