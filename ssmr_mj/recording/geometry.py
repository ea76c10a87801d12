"""MJCF -> Rerun: the compiled model's visible geoms as Rerun archetypes, static, in their
bodies' frames (or the world's), and the conversions of MuJoCo's poses."""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
import rerun as rr
from scipy.spatial.transform import Rotation

from ..errors import ModelError
from .entities import ENTITIES

#: MuJoCo geom groups drawn (MuJoCo's viewer shows 0-2 by default; 3+ are collision helpers).
VISIBLE_GROUPS = (0, 1, 2)


def _xyzw(q_wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo (w, x, y, z) -> Rerun and scipy (x, y, z, w), along the last axis (values kept)."""
    return np.asarray(q_wxyz, dtype=np.float64)[..., [1, 2, 3, 0]]


def _rotation(q_wxyz: np.ndarray) -> Rotation:
    """The rotation of a MuJoCo quaternion (w, x, y, z)."""
    return Rotation.from_quat(_xyzw(q_wxyz))


def _rgba255(rgba: np.ndarray) -> list[int]:
    return [round(float(np.clip(v, 0.0, 1.0)) * 255) for v in rgba]


def entity_part(name: str) -> str:
    return rr.escape_entity_path_part(name)


def _geom_archetype(model: Any, g: int, pos: np.ndarray, rot: Rotation) -> Any | None:
    """The Rerun archetype drawing geom g at pose (pos [m], rot) in its parent entity's frame.

    Returns None for geom types that are not drawn (height fields, SDFs).
    """
    gt = mujoco.mjtGeom
    typ = int(model.geom_type[g])
    size = np.asarray(model.geom_size[g], dtype=np.float64)
    mat = int(model.geom_matid[g])
    rgba = model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[g]
    color = [_rgba255(rgba)]
    q = [rot.as_quat()]
    c = [pos]
    solid = rr.components.FillMode.Solid
    if typ == gt.mjGEOM_BOX:
        return rr.Boxes3D(
            half_sizes=[size], centers=c, quaternions=q, colors=color, fill_mode=solid
        )
    if typ == gt.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(
            half_sizes=[[size[0]] * 3], centers=c, quaternions=q, colors=color, fill_mode=solid
        )
    if typ == gt.mjGEOM_ELLIPSOID:
        return rr.Ellipsoids3D(
            half_sizes=[size], centers=c, quaternions=q, colors=color, fill_mode=solid
        )
    if typ == gt.mjGEOM_CYLINDER:  # MuJoCo: radius, half-length along local z, centred
        return rr.Cylinders3D(
            lengths=[2 * size[1]],
            radii=[size[0]],
            centers=c,
            quaternions=q,
            colors=color,
            fill_mode=solid,
        )
    if typ == gt.mjGEOM_CAPSULE:  # Rerun capsules run from the origin along +z
        start = pos + rot.apply([0.0, 0.0, -size[1]])
        return rr.Capsules3D(
            lengths=[2 * size[1]], radii=[size[0]], translations=[start], quaternions=q,
            colors=color,
        )  # fmt: skip
    if typ == gt.mjGEOM_MESH:
        m = int(model.geom_dataid[g])
        va, vn = int(model.mesh_vertadr[m]), int(model.mesh_vertnum[m])
        fa, fn = int(model.mesh_faceadr[m]), int(model.mesh_facenum[m])
        verts = np.asarray(model.mesh_vert[va : va + vn], dtype=np.float64)
        verts = rot.apply(verts) + pos
        faces = np.asarray(model.mesh_face[fa : fa + fn], dtype=np.uint32)
        return rr.Mesh3D(vertex_positions=verts, triangle_indices=faces, albedo_factor=color[0])
    if typ == gt.mjGEOM_PLANE:
        hx, hy = size[0], size[1]
        return rr.Boxes3D(
            half_sizes=[[hx, hy, 0.0]], centers=c, quaternions=q, colors=color, fill_mode=solid
        )
    return None


def _geom_name(model: Any, g: int) -> str:
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g)
    return name if name else f"geom_{g}"


def _body_name(model: Any, b: int) -> str:
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b)
    return name if name else f"body_{b}"


def _relative_pose(
    p_parent: np.ndarray, r_parent: Rotation, p_child: np.ndarray, r_child: Rotation
) -> tuple[np.ndarray, Rotation]:
    """Pose of child in the parent's frame (positions [m] in the world frame)."""
    inv = r_parent.inv()
    return inv.apply(np.asarray(p_child) - np.asarray(p_parent)), inv * r_child


def _free_root_body(model: Any) -> int:
    """The robot's root: the body of the first free joint."""
    for j in range(model.njnt):
        if int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE):
            return int(model.jnt_bodyid[j])
    raise ModelError("recording: the model has no free joint, so no chassis to place from q")


def _log_model_geoms(
    rec: rr.RecordingStream, model: Any, attach: dict[int, str]
) -> tuple[bool, float]:
    """Log every visible geom static: under the entity of its nearest attached ancestor body, in
    that body's frame at the rest pose (keyframe ``home`` if the model has it, else qpos0), else
    in the world at its rest pose. Returns (floor_logged, z0), z0 the height [m] of the first
    attached body at the rest pose."""
    data = mujoco.MjData(model)
    home = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
    if home >= 0:  # the rest pose, when the model has one; else qpos0
        mujoco.mj_resetDataKeyframe(model, data, home)
    mujoco.mj_kinematics(model, data)
    floor = False
    for g in range(model.ngeom):
        if int(model.geom_group[g]) not in VISIBLE_GROUPS:
            continue
        mat = int(model.geom_matid[g])
        alpha = (model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[g])[3]
        if alpha <= 0:
            continue
        gp = np.array(data.geom_xpos[g])
        gr = Rotation.from_matrix(np.reshape(data.geom_xmat[g], (3, 3)))
        b = int(model.geom_bodyid[g])
        anc = b
        while anc > 0 and anc not in attach:
            anc = int(model.body_parentid[anc])
        if anc > 0:
            pos, rot = _relative_pose(data.xpos[anc], _rotation(data.xquat[anc]), gp, gr)
            entity = f"{attach[anc]}/{entity_part(_geom_name(model, g))}"
        else:
            pos, rot = gp, gr
            is_plane = int(model.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_PLANE)
            if is_plane and not floor and model.geom_size[g][0] > 0 and model.geom_size[g][1] > 0:
                entity = ENTITIES["floor"]
                floor = True
            elif is_plane:
                continue  # an infinite plane: the floor box spanning the run is drawn instead
            else:
                entity = f"world/scene/{entity_part(_geom_name(model, g))}"
        arch = _geom_archetype(model, g, pos, rot)
        if arch is not None:
            rec.log(entity, arch, static=True)
    z0 = float(data.xpos[next(iter(attach))][2]) if attach else 0.0
    return floor, z0
