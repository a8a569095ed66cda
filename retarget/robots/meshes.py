"""Mesh collision shapes: a URDF `<mesh>` is collided as its convex hull (what MuJoCo collides a mesh as), so a mesh
shape is kept as its hull's vertices. STL (binary or ASCII) and Wavefront OBJ files are read here with numpy.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from retarget.errors import RobotFileError
from retarget.io import derived_file

MESH_SUFFIXES = (".stl", ".obj")


STL_RECORD = np.dtype([("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])  # a binary STL triangle


def _is_binary_stl(data: bytes) -> bool:
    """Whether STL bytes are binary: an 80-byte header, a triangle count, 50 bytes per triangle."""
    return len(data) >= 84 and len(data) == 84 + STL_RECORD.itemsize * int.from_bytes(data[80:84], "little")


def _stl_points(data: bytes) -> np.ndarray:
    """(3 F, 3) triangle corners of an STL file's bytes, binary or ASCII."""
    if _is_binary_stl(data):
        return np.frombuffer(data, dtype=STL_RECORD, offset=84)["v"].reshape(-1, 3).astype(float)
    words = data.decode("ascii", errors="replace").split()
    return np.array([words[i + 1:i + 4] for i, w in enumerate(words) if w == "vertex"], dtype=float).reshape(-1, 3)


def _binary_stl(ascii_stl: bytes) -> bytes:
    """The binary STL of an ASCII STL's bytes (normals left zero: readers compute their own)."""
    corners = _stl_points(ascii_stl).reshape(-1, 3, 3)
    rec = np.zeros(len(corners), dtype=STL_RECORD)
    rec["v"] = corners
    return b"binary copy written by retarget".ljust(80) + len(rec).to_bytes(4, "little") + rec.tobytes()


def simulator_mesh_file(path: Path) -> Path:
    """The file MuJoCo reads for the mesh file `path`: the file itself, or for an ASCII STL (MuJoCo reads binary STL
    only) its binary copy, written once per content into the user's cache folder."""
    if path.suffix.lower() != ".stl":
        return path
    data = path.read_bytes()
    return path if _is_binary_stl(data) else derived_file("meshes", data, ".stl", _binary_stl)


def _obj_points(data: bytes) -> np.ndarray:
    """(V, 3) vertices ("v x y z" lines) of an OBJ file's bytes."""
    rows = [line.split()[1:4] for line in data.decode("utf-8", errors="replace").splitlines()
            if line.startswith("v ")]
    return np.array(rows, dtype=float).reshape(-1, 3)


def mesh_points(path: Path, urdf: Path, where: str) -> np.ndarray:
    """(V, 3) vertices of an STL or OBJ mesh file, in the file's units. A file of another format or one that cannot
    be read gets a `RobotFileError` on the URDF element that names it (`urdf`, `where`); one without vertices a
    `RobotFileError` on the mesh file."""
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise RobotFileError(f"mesh file {path.name!r} is neither STL nor OBJ", file=urdf, where=where,
                             fix="export the collision mesh as STL or OBJ")
    try:
        data = path.read_bytes()
        points = _stl_points(data) if path.suffix.lower() == ".stl" else _obj_points(data)
    except OSError as exc:
        raise RobotFileError(f"cannot read mesh file {str(path)!r}: {exc.strerror}", file=urdf, where=where,
                             fix="give the mesh's path relative to the URDF's folder") from None
    except ValueError:
        points = np.empty((0, 3))
    if len(points) < 4 or not np.isfinite(points).all():
        raise RobotFileError("the mesh holds no readable vertices", file=path, where=f"named by {urdf.name} {where}",
                             fix="export the collision mesh as binary or ASCII STL, or OBJ")
    return points


def convex_hull(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The convex hull of points (V, 3): its vertices (K, 3) and triangles (F, 3) of indices into them, each wound
    counter-clockwise seen from outside. Raises `QhullError` for flat or degenerate point sets."""
    hull = ConvexHull(points)
    verts = points[hull.vertices]
    index = {int(v): k for k, v in enumerate(hull.vertices)}
    faces = np.array([[index[int(i)] for i in s] for s in hull.simplices], dtype=int)
    a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    inward = np.einsum("fi,fi->f", np.cross(b - a, c - a), hull.equations[:, :3]) < 0
    faces[inward] = faces[inward][:, ::-1]
    return verts, faces


def hull_vertices(path: Path, scale: tuple[float, float, float], urdf: Path, where: str) -> np.ndarray:
    """(K, 3) vertices (m) of the convex hull of a mesh file scaled by `scale` (3,), in the mesh's own frame (the
    URDF collision origin's), for the element `where` of `urdf` that names it. A flat or degenerate mesh gets a
    `RobotFileError`."""
    points = mesh_points(path, urdf, where) * np.asarray(scale, dtype=float)
    try:
        return convex_hull(points)[0]
    except QhullError:
        raise RobotFileError("the mesh is flat or degenerate: it has no convex hull", file=path,
                             where=f"named by {urdf.name} {where}",
                             fix="use a closed mesh with volume (or a box, sphere, cylinder or capsule)") from None
