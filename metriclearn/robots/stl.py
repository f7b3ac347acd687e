"""Binary STL: read a triangle mesh as shared vertices and faces, write one back.

A binary STL is an 80-byte header, a little-endian uint32 triangle count and 50 bytes per
triangle (a float32 normal, three float32 corners, a uint16 attribute). Reading merges corners
with equal coordinates into one vertex, so the faces index a (V, 3) vertex array.

>>> import numpy as np
>>> vertices = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
>>> faces = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
>>> v, f = read_stl(write_stl(vertices, faces, b"tetrahedron"), "tetrahedron.stl")
>>> v.shape, f.shape, bool((v[f] == vertices[faces]).all())
((4, 3), (4, 3), True)
"""

from __future__ import annotations

import numpy as np

from metriclearn.errors import MetricLearnError

__all__ = ["read_stl", "write_stl"]

_RECORD = np.dtype([("normal", "<f4", 3), ("corners", "<f4", (3, 3)), ("attribute", "<u2")])


def read_stl(data: bytes, where: str) -> tuple[np.ndarray, np.ndarray]:
    """The (V, 3) float64 vertices and (F, 3) int64 faces of binary STL bytes (`where` names them in errors)."""
    if len(data) < 84:
        raise MetricLearnError(f"{where}: {len(data)} bytes is too short for a binary STL (80-byte header and a count)")
    count = int(np.frombuffer(data, "<u4", 1, 80)[0])
    if len(data) != 84 + 50 * count:
        raise MetricLearnError(
            f"{where}: {len(data)} bytes, but a binary STL of {count} triangles has {84 + 50 * count}; expected a binary STL"
        )
    corners = np.frombuffer(data, _RECORD, count, 84)["corners"].reshape(-1, 3).astype(np.float64)
    vertices, inverse = np.unique(corners, axis=0, return_inverse=True)
    return vertices, inverse.reshape(-1, 3).astype(np.int64)


def write_stl(vertices: np.ndarray, faces: np.ndarray, header: bytes) -> bytes:
    """Binary STL bytes of a mesh: float32 corners, unit face normals, `header` padded to 80 bytes."""
    if len(header) > 80:
        raise MetricLearnError(f"STL header {header!r} has {len(header)} bytes; expected at most 80")
    corners = np.asarray(vertices, dtype=np.float64)[np.asarray(faces)]
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    length = np.linalg.norm(normal, axis=1, keepdims=True)
    records = np.zeros(len(corners), _RECORD)
    records["normal"] = np.divide(normal, length, out=np.zeros_like(normal), where=length > 0)
    records["corners"] = corners
    return header.ljust(80, b" ") + np.uint32(len(records)).astype("<u4").tobytes() + records.tobytes()
