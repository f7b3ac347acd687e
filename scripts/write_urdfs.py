"""Write the shipped URDFs (metriclearn/robots/urdf/) from the robots' joint tables.

    python scripts/write_urdfs.py

tests/test_robots.py checks that the shipped files match the tables.
"""

from pathlib import Path

from metriclearn import robots

URDF_DIR = Path(robots.__file__).parent / "urdf"

if __name__ == "__main__":
    for name in robots.ROBOTS:
        path = URDF_DIR / f"{name}.urdf"
        path.write_text(robots.load(name).urdf)
        print(f"wrote {path}")
