"""Object meshes: exported from the simulator's objects, loaded from files.

The vision pipeline registers an object's mesh to what the depth camera sees,
so every object needs a mesh in its own frame (the body frame of
:mod:`acpl.sim.objects`: origin on the table-contact plane at its centre, z up,
metres). :func:`object_mesh` builds it from the object's collision primitives in
a compiled model (stickers left out); :func:`export_meshes` writes them as OBJ,
STL or GLB files and :func:`load_mesh` reads any of these back, so a user's own
scanned or generated meshes go in the same way.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import trimesh

from acpl.errors import InputError, MissingError
from acpl.geometry import make_pose, quat_to_matrix

FORMATS = ("obj", "stl", "glb")


def _primitive(model: mujoco.MjModel, gid: int) -> trimesh.Trimesh:
    """One geom as a mesh in its own frame."""
    kind, size = model.geom_type[gid], model.geom_size[gid]
    G = mujoco.mjtGeom
    if kind == G.mjGEOM_BOX:
        return trimesh.creation.box(extents=2 * size)
    if kind == G.mjGEOM_CYLINDER:
        return trimesh.creation.cylinder(radius=size[0], height=2 * size[1], sections=48)
    if kind == G.mjGEOM_CAPSULE:  # trimesh's height is the cylinder part, along z like MuJoCo's
        return trimesh.creation.capsule(height=2 * size[1], radius=size[0], count=[24, 24])
    if kind == G.mjGEOM_SPHERE:
        return trimesh.creation.icosphere(subdivisions=2, radius=size[0])
    if kind == G.mjGEOM_ELLIPSOID:
        m = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
        m.apply_scale(size)
        return m
    if kind == G.mjGEOM_MESH:
        mid = model.geom_dataid[gid]
        v0, nv = model.mesh_vertadr[mid], model.mesh_vertnum[mid]
        f0, nf = model.mesh_faceadr[mid], model.mesh_facenum[mid]
        return trimesh.Trimesh(model.mesh_vert[v0:v0 + nv].copy(), model.mesh_face[f0:f0 + nf].copy(), process=False)
    raise InputError(f"geom {model.geom(gid).name or gid} has a type ({kind}) with no mesh")


def object_mesh(model: mujoco.MjModel, body: str) -> trimesh.Trimesh:
    """The surface of body ``body`` in its own frame, from its geoms (markers excluded)."""
    bid = model.body(body).id
    parts = []
    for gid in np.flatnonzero(model.geom_bodyid == bid):
        if "/marker" in model.geom(gid).name:
            continue
        m = _primitive(model, gid)
        m.apply_transform(make_pose(quat_to_matrix(model.geom_quat[gid]), model.geom_pos[gid]))
        parts.append(m)
    if not parts:
        raise InputError(f"body {body!r} has no geoms to make a mesh from")
    return trimesh.util.concatenate(parts)


def export_meshes(model: mujoco.MjModel, bodies: list[str], out_dir: str | Path, fmt: str = "obj") -> dict[str, Path]:
    """Write each body's mesh to ``out_dir/<body>.<fmt>``; returns the paths."""
    if fmt not in FORMATS:
        raise InputError(f"unknown mesh format {fmt!r}; choose one of {', '.join(FORMATS)}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {}
    for b in bodies:
        p = out / f"{b}.{fmt}"
        object_mesh(model, b).export(p)
        paths[b] = p
    return paths


def load_mesh(path: str | Path) -> trimesh.Trimesh:
    """One mesh from an OBJ, STL or GLB file (a GLB scene's parts are merged), in metres."""
    p = Path(path)
    if not p.exists():
        raise MissingError(f"no mesh file at {p}")
    if p.suffix.lower().lstrip(".") not in FORMATS:
        raise InputError(f"{p}: mesh files must be one of {', '.join(FORMATS)}")
    mesh = trimesh.load(p, force="mesh")
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InputError(f"{p} holds no triangles")
    return mesh


def surface_points(mesh: trimesh.Trimesh, spacing: float = 0.002, seed: int = 0,
                   max_down: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """Points spread over the surface about ``spacing`` metres apart (the registration target),
    without the faces that look down (normal z < -``max_down``): cameras above a table never
    see an object's underside, and a vessel's underside would match its floor 1 wall thickness off.
    Returns the points and their outward face normals, (N, 3) each."""
    n = max(200, int(mesh.area / spacing**2))
    pts, faces = trimesh.sample.sample_surface(mesh, 2 * n, seed=seed)  # ICP thins them to `spacing`
    keep = mesh.face_normals[faces][:, 2] >= -max_down
    return np.asarray(pts[keep], dtype=np.float64), np.asarray(mesh.face_normals[faces][keep], dtype=np.float64)
