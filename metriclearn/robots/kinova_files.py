"""The vendored Kinova j2s7s300 meshes (metriclearn/robots/meshes/jaco7/): derived from kinova-ros, checked
against their record.

`vendor` reads each mesh (`MESHES`) of kinova-ros at the pinned `COMMIT` from a git directory or
checkout (``git show COMMIT:PATH``), simplifies it with fast-simplification (quadric decimation,
the `vendor` extra) to the fewest triangles among `REDUCTIONS` x `AGGRESSIVENESS` whose measured
symmetric Hausdorff distance to the original stays within `KEEP_WITHIN` (half the 1 mm bound, for what sampling can
miss), writes it as binary STL and records in SOURCE.json per file the source path, the source's
and the vendored file's SHA-256, both triangle counts and the measured distance. LICENSE (written
too) is kinova-ros's BSD-3-Clause license. `check` compares the files with SOURCE.json, without
the network or the source. ``scripts/vendor_kinova.py`` is its command line.

The Hausdorff distance is measured in both directions over `SAMPLES` seeded area-uniform surface
points and every vertex of one mesh, each point's exact distance to the other mesh's triangles
taken with FCL.

>>> check()
[]
"""

from __future__ import annotations

import hashlib
import json
import math
import subprocess
from pathlib import Path

import numpy as np

from metriclearn.errors import MetricLearnError
from metriclearn.robots.stl import read_stl, write_stl

__all__ = ["MESH_FOLDER", "SOURCE", "REPOSITORY", "COMMIT", "MESHES", "check", "hausdorff", "vendor"]

#: Where the link meshes are shipped.
MESH_FOLDER = Path(__file__).resolve().parent / "meshes" / "jaco7"
SOURCE = "SOURCE.json"
REPOSITORY = "Kinovarobotics/kinova-ros"
COMMIT = "924781d3dfe241b2b94b3c72a804b80d3658cf02"
#: The j2s7s300 links' meshes, the 3-finger hand's fingers and the actuators' rings (kinova_description/meshes/).
MESHES = (
    "base",
    "shoulder",
    "arm_half_1",
    "arm_half_2",
    "forearm",
    "wrist_spherical_1",
    "wrist_spherical_2",
    "hand_3finger",
    "finger_proximal",
    "finger_distal",
    "ring_big",
    "ring_small",
)
#: Fractions of the triangles removed that are tried; the candidate with the fewest triangles within `KEEP_WITHIN` is
#: kept (the original where none is).
REDUCTIONS = (0.97, 0.95, 0.92, 0.9, 0.85, 0.8, 0.7, 0.6, 0.5, 0.3)
KEEP_WITHIN = 0.5e-3
SAMPLES = 20000
#: fast-simplification's aggressiveness values tried per reduction: the decimation is not monotone in either, and a
#: small feature (a connector on the base) is kept by some and lost by others.
AGGRESSIVENESS = (3, 5, 1)


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _source_path(name: str) -> str:
    return f"kinova_description/meshes/{name}.STL"


def _read_source(source: Path, name: str) -> bytes:
    result = subprocess.run(
        ["git", "-C", str(source), "show", f"{COMMIT}:{_source_path(name)}"], capture_output=True, check=False
    )
    if result.returncode != 0:
        raise MetricLearnError(
            f"kinova-ros source {str(source)!r}: cannot read {_source_path(name)} at commit {COMMIT} "
            f"({result.stderr.decode(errors='replace').strip()}); expected a git directory or checkout of {REPOSITORY}"
        )
    return result.stdout


def _surface_points(vertices: np.ndarray, faces: np.ndarray, n: int, seed: int) -> np.ndarray:
    """`n` seeded points uniform over the surface by area, and every vertex: (n + V, 3)."""
    corners = vertices[faces]
    area = np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1)
    rng = np.random.default_rng(seed)
    which = rng.choice(len(faces), size=n, p=area / area.sum())
    u, v = rng.random((2, n))
    flip = u + v > 1
    u, v = np.where(flip, 1 - u, u), np.where(flip, 1 - v, v)
    a, b, c = corners[which, 0], corners[which, 1], corners[which, 2]
    return np.vstack([a + u[:, None] * (b - a) + v[:, None] * (c - a), vertices])


def _farthest(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray, bound: float) -> float:
    """The largest distance from `points` to the triangles of a mesh (FCL: exact point-triangle distances), or the
    first one found above `bound`."""
    import fcl

    model = fcl.BVHModel()
    model.beginModel(len(vertices), len(faces))
    model.addSubModel(vertices, faces)
    model.endModel()
    mesh, point = fcl.CollisionObject(model), fcl.CollisionObject(fcl.Sphere(0.0))
    request, farthest = fcl.DistanceRequest(), 0.0
    for p in points:
        point.setTranslation(p)
        farthest = max(farthest, fcl.distance(mesh, point, request, fcl.DistanceResult()))
        if farthest > bound:
            break
    return farthest


def hausdorff(
    a: tuple[np.ndarray, np.ndarray],
    b: tuple[np.ndarray, np.ndarray],
    samples: int = SAMPLES,
    bound: float = math.inf,
) -> float:
    """The symmetric Hausdorff distance between meshes (vertices, faces), measured over sampled surface points; once
    above `bound`, some distance above it."""
    there = _farthest(_surface_points(*a, samples, 0), *b, bound)
    return there if there > bound else max(there, _farthest(_surface_points(*b, samples, 1), *a, bound))


def _simplified(name: str, original: tuple[np.ndarray, np.ndarray]) -> tuple[bytes, dict]:
    """The vendored STL bytes of one mesh and how it was made: reduction, aggressiveness, measured Hausdorff (m).

    Every (reduction, aggressiveness) pair is decimated (a low aggressiveness can stop short of the reduction), and
    the candidates are measured from the fewest triangles up; the original is the last."""
    import fast_simplification

    header = f"metriclearn: kinova-ros {COMMIT[:12]} {name}".encode()
    candidates = [(len(original[1]), 0.0, None, write_stl(*original, header))]
    for reduction in REDUCTIONS:
        for agg in AGGRESSIVENESS:
            mesh = fast_simplification.simplify(*original, reduction, agg=agg)
            candidates.append((len(mesh[1]), reduction, agg, write_stl(*mesh, header)))
    for _, reduction, agg, data in sorted(candidates, key=lambda candidate: candidate[:2]):
        distance = hausdorff(original, read_stl(data, name), bound=KEEP_WITHIN)
        if distance <= KEEP_WITHIN:
            return data, {"reduction": reduction, "aggressiveness": agg, "hausdorff_m": round(distance, 9)}
    raise MetricLearnError(f"{name}: the original mesh as written is {distance} m from itself; expected 0")


def vendor(source: Path, target: Path = MESH_FOLDER) -> dict:
    """Derive the meshes from a kinova-ros git directory or checkout into `target`; write SOURCE.json and LICENSE."""
    target.mkdir(parents=True, exist_ok=True)
    files = {}
    for name in MESHES:
        data = _read_source(source, name)
        original = read_stl(data, _source_path(name))
        vendored, made = _simplified(name, original)
        (target / f"{name}.stl").write_bytes(vendored)
        files[f"{name}.stl"] = {
            "source": _source_path(name),
            "source_sha256": _sha256(data),
            "sha256": _sha256(vendored),
            "source_triangles": len(original[1]),
            "triangles": len(read_stl(vendored, name)[1]),
            **made,
        }
    record = {"repository": REPOSITORY, "commit": COMMIT, "license": "BSD-3-Clause", "files": files}
    (target / SOURCE).write_text(json.dumps(record, indent=2, sort_keys=True) + "\n")
    (target / "LICENSE").write_bytes(_read_license(source))
    return record


def _read_license(source: Path) -> bytes:
    return subprocess.run(
        ["git", "-C", str(source), "show", f"{COMMIT}:LICENSE"], capture_output=True, check=True
    ).stdout


def check(target: Path = MESH_FOLDER) -> list[str]:
    """The vendored files whose bytes differ from SOURCE.json (or are missing)."""
    record = json.loads((target / SOURCE).read_text())
    return [
        name
        for name, entry in record["files"].items()
        if not (target / name).is_file() or _sha256((target / name).read_bytes()) != entry["sha256"]
    ]
