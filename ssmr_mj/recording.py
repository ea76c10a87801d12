"""Rerun recordings (``recording.rrd``) of one run log, written headless, and the viewer launcher.

The recording is the 3D scene and the paper's signals on one timeline ``sim_time`` (a duration,
seconds of simulation time). Entity paths are a contract (``ENTITIES``, listed in docs/outputs.md):

3D, under ``world/`` (world frame, z up, metres):

- ``world/floor``: the floor (the model's plane geom, or a box spanning the run when it is
  infinite or there is no model), static;
- ``world/patches``: friction patches of ``meta["patches"]`` on the floor, labelled with mu, static;
- ``world/reference``: the reference path (X_r, Y_r) as a line strip, static;
- ``world/robot/<body>``: one entity per body with its pose over time (``Transform3D``), and the
  body's geoms from the compiled model under it (``world/robot/<body>/<geom>``, static, in the body
  frame). With ``body_pos``/``body_quat`` in the log every body named in ``meta["bodies"]`` moves
  with its logged pose; without them (the velocity-input plants) the chassis (the model's free
  body) is placed at (X, Y, z0) with yaw theta from ``q``, and all robot geoms ride on it;
- ``world/trail``: the path driven so far (a line strip growing with time);
- ``world/icr``: the instantaneous centre of rotation, the pose applied to (p_Ix, 0), shown while
  |omega| >= ``ICR_OMEGA_MIN`` (empty otherwise);
- ``world/wheel_contacts``: the four wheel contact points ``wheel_xy``.

3D data are sampled at ``rate_3d`` [Hz] (default 30 Hz), the time series at every logged sample.

Time series (``rr.Scalars``, names and colours in static ``rr.SeriesLines``):

- ``plots/errors``: theta - theta_r [rad], X - X_r [m], Y - Y_r [m] (paper Figs. 3, 7);
- ``plots/velocities``: omega [rad/s], v_x [m/s], v_y [m/s] measured, omega_d, v_xd commanded
  (Figs. 4, 8);
- ``plots/aux``: z1, z2, z3 (Fig. 5);
- ``plots/icr``: p_Ix [m] with its bounds, rear axle -b and front axle a (Fig. 6);
- ``plots/zs``: z_s [m] (Fig. 6);
- ``plots/torques``: tau_L, tau_R [N m] (NaN on velocity-input plants);
- ``plots/wheels``: N_1..N_4 [N]; ``plots/wheels/mu``: mu_1..mu_4 [-];
- ``plots/scaling``: the scaling factor s [-];
- ``plots/friction``: the friction estimate mu_hat, the friction the limits were read at and the
  lowest true mu_i [-]; ``plots/limit``: the limit a_max(t) and the measured |v_x omega| [m/s^2]
  (``_log_friction_limit``).

NaN samples (p_Ix at omega ~ 0, torques of the paper's plants) are logged as NaN, never replaced.
Poses that are not finite (the tail of a diverged run) are left out of the 3D view only.
"""

from __future__ import annotations

import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any
from urllib.parse import quote

import mujoco
import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb
from scipy.spatial.transform import Rotation

from .errors import InputError, ModelError
from .metrics import ICR_OMEGA_MIN
from .plant_base import WHEELS
from .runlog import RunLog

#: Rerun application id of every recording.
APP_ID = "ssmr-mj"
#: Name of the timeline (a duration: simulation time [s]).
TIMELINE = "sim_time"
#: File name of the recording inside a run folder.
RECORDING_NAME = "recording.rrd"
#: MuJoCo geom groups drawn (MuJoCo's viewer shows 0-2 by default; 3+ are collision helpers).
VISIBLE_GROUPS = (0, 1, 2)
#: The trail's full history is kept at every TRAIL_DECIMATE-th 3D frame, the newest part at every
#: 3D frame, so its size grows linearly, not quadratically, with the run's length.
TRAIL_DECIMATE = 6

#: Contract entity paths.
ENTITIES: dict[str, str] = {
    "floor": "world/floor",
    "patches": "world/patches",
    "reference": "world/reference",
    "robot": "world/robot",
    "trail": "world/trail",
    "icr": "world/icr",
    "wheel_contacts": "world/wheel_contacts",
    "errors": "plots/errors",
    "velocities": "plots/velocities",
    "aux": "plots/aux",
    "icr_plot": "plots/icr",
    "zs": "plots/zs",
    "torques": "plots/torques",
    "wheels": "plots/wheels",
    "wheels_mu": "plots/wheels/mu",
    "scaling": "plots/scaling",
    "friction": "plots/friction",
    "limit": "plots/limit",
}

_C_THETA = (31, 119, 180)
_C_X = (255, 127, 14)
_C_Y = (44, 160, 44)
_C_CMD = ((120, 170, 220), (255, 190, 130))
_C_WHEEL = ((214, 39, 40), (148, 103, 189), (140, 86, 75), (227, 119, 194))
_C_BOUND = (128, 128, 128)


# --------------------------------------------------------------------------------------------
# small helpers


def _xyzw(q_wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo (w, x, y, z) -> Rerun and scipy (x, y, z, w), along the last axis (values kept)."""
    return np.asarray(q_wxyz, dtype=np.float64)[..., [1, 2, 3, 0]]


def _rotation(q_wxyz: np.ndarray) -> Rotation:
    """The rotation of a MuJoCo quaternion (w, x, y, z)."""
    return Rotation.from_quat(_xyzw(q_wxyz))


def _rgba255(rgba: np.ndarray) -> list[int]:
    return [round(float(np.clip(v, 0.0, 1.0)) * 255) for v in rgba]


def _entity_part(name: str) -> str:
    return rr.escape_entity_path_part(name)


def _indices_at_rate(t: np.ndarray, rate: float) -> np.ndarray:
    """Indices of the first samples at or after t0 + k / rate, plus the last sample."""
    if len(t) == 0:
        return np.zeros(0, dtype=np.int64)
    grid = np.arange(t[0], t[-1], 1.0 / rate)
    idx = np.searchsorted(t, grid - 1e-12 * max(1.0, abs(t[-1])), side="left")
    idx = np.unique(np.append(idx[idx < len(t)], len(t) - 1))
    return idx.astype(np.int64)


def _check_log(log: RunLog, rate_3d: float) -> None:
    if not isinstance(log, RunLog):
        raise InputError(f"recording: expected a RunLog, got {type(log).__name__}")
    if not (isinstance(rate_3d, int | float) and math.isfinite(rate_3d) and rate_3d > 0):
        raise InputError(f"recording: rate_3d must be a finite positive rate [Hz], got {rate_3d!r}")
    t = np.asarray(log["t"], dtype=np.float64)
    if log.n < 1:
        raise InputError("recording: the run log has no samples")
    if not np.all(np.isfinite(t)):
        raise InputError("recording: the time vector 't' has non-finite samples")
    if log.n > 1 and not np.all(np.diff(t) > 0):
        raise InputError("recording: the time vector 't' is not strictly increasing")
    for name in ("q", "q_r"):
        if name not in log.signals:
            raise InputError(f"recording: the run log has no signal {name!r}")
    has_pos = "body_pos" in log.signals
    has_quat = "body_quat" in log.signals
    if has_pos != has_quat:
        raise InputError("recording: body_pos and body_quat must be logged together")
    if has_pos:
        pos, quat = log["body_pos"], log["body_quat"]
        bodies = log.meta.get("bodies")
        if not isinstance(bodies, list | tuple) or not all(isinstance(b, str) for b in bodies):
            raise InputError("recording: body_pos is logged but meta['bodies'] is not a name list")
        nb = len(bodies)
        if pos.shape[1:] != (nb, 3) or quat.shape[1:] != (nb, 4):
            raise InputError(
                f"recording: body_pos {pos.shape[1:]} / body_quat {quat.shape[1:]} do not match "
                f"{nb} bodies in meta['bodies'] (expected ({nb}, 3) / ({nb}, 4))"
            )


def _patches(meta: dict[str, Any]) -> list[dict[str, float]]:
    raw = meta.get("patches", []) or []
    if not isinstance(raw, list | tuple):
        raise InputError("recording: meta['patches'] must be a list of patch dicts")
    out = []
    for i, p in enumerate(raw):
        if not isinstance(p, dict):
            raise InputError(f"recording: meta['patches'][{i}] is not a dict")
        try:
            vals = {k: float(p[k]) for k in ("x_min", "x_max", "y_min", "y_max", "mu")}
        except KeyError as e:
            raise InputError(f"recording: meta['patches'][{i}] has no key {e.args[0]!r}") from None
        except (TypeError, ValueError):
            raise InputError(f"recording: meta['patches'][{i}] has a non-numeric value") from None
        if not all(math.isfinite(v) for v in vals.values()):
            raise InputError(f"recording: meta['patches'][{i}] has a non-finite value")
        if vals["x_max"] <= vals["x_min"] or vals["y_max"] <= vals["y_min"]:
            raise InputError(f"recording: meta['patches'][{i}] is empty (max <= min)")
        out.append(vals)
    return out


# --------------------------------------------------------------------------------------------
# geometry from the compiled model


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
            entity = f"{attach[anc]}/{_entity_part(_geom_name(model, g))}"
        else:
            pos, rot = gp, gr
            is_plane = int(model.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_PLANE)
            if is_plane and not floor and model.geom_size[g][0] > 0 and model.geom_size[g][1] > 0:
                entity = ENTITIES["floor"]
                floor = True
            elif is_plane:
                continue  # an infinite plane: the floor box spanning the run is drawn instead
            else:
                entity = f"world/scene/{_entity_part(_geom_name(model, g))}"
        arch = _geom_archetype(model, g, pos, rot)
        if arch is not None:
            rec.log(entity, arch, static=True)
    z0 = float(data.xpos[next(iter(attach))][2]) if attach else 0.0
    return floor, z0


# --------------------------------------------------------------------------------------------
# the recording


def default_blueprint(has_torques: bool = True) -> rrb.Blueprint:
    """The default layout: the 3D view on the left, the paper's plots in a grid on the right."""
    plots: list[Any] = [
        rrb.TimeSeriesView(origin=ENTITIES["errors"], name="tracking errors (Fig. 3)"),
        rrb.TimeSeriesView(origin=ENTITIES["velocities"], name="velocities (Fig. 4)"),
        rrb.TimeSeriesView(origin=ENTITIES["aux"], name="auxiliary errors z (Fig. 5)"),
        rrb.TimeSeriesView(origin=ENTITIES["icr_plot"], name="ICR p_Ix [m] (Fig. 6)"),
        rrb.TimeSeriesView(origin=ENTITIES["zs"], name="filtered error z_s (Fig. 6)"),
        rrb.TimeSeriesView(origin=ENTITIES["scaling"], name="scaling factor s"),
        rrb.TimeSeriesView(
            origin=ENTITIES["wheels"], contents=f"+ {ENTITIES['wheels']}", name="normal forces [N]"
        ),
        rrb.TimeSeriesView(origin=ENTITIES["wheels_mu"], name="friction mu_i"),
        rrb.TimeSeriesView(origin=ENTITIES["friction"], name="friction estimate mu_hat"),
        rrb.TimeSeriesView(origin=ENTITIES["limit"], name="limit a_max(t) [m/s^2]"),
    ]
    if has_torques:
        plots.append(rrb.TimeSeriesView(origin=ENTITIES["torques"], name="torques [N m]"))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="world", name="3D (world frame)"),
            rrb.Grid(*plots, grid_columns=2),
            column_shares=[1.0, 1.4],
        )
    )


def _series(
    rec: rr.RecordingStream,
    entity: str,
    times: rr.TimeColumn,
    values: np.ndarray,
    names: list[str],
    colors: list[tuple[int, int, int]],
    widths: list[float] | None = None,
) -> None:
    rec.log(entity, rr.SeriesLines(names=names, colors=colors, widths=widths), static=True)
    vals = np.asarray(values, dtype=np.float64).reshape(len(values), -1)
    rec.send_columns(entity, indexes=[times], columns=rr.Scalars.columns(scalars=vals))


def _log_series(rec: rr.RecordingStream, log: RunLog, icr_low: float, icr_high: float) -> None:
    t = np.asarray(log["t"], dtype=np.float64)
    times = rr.TimeColumn(TIMELINE, duration=t)
    sig = log.signals
    n = log.n
    _series(
        rec, ENTITIES["errors"], times, log["err"],
        ["theta - theta_r [rad]", "X - X_r [m]", "Y - Y_r [m]"], [_C_THETA, _C_X, _C_Y],
    )  # fmt: skip
    eta = log["eta"]
    cmd = sig.get("eta_cmd", np.full((n, 2), np.nan))
    _series(
        rec, ENTITIES["velocities"], times, np.column_stack([eta, cmd]),
        ["omega [rad/s]", "v_x [m/s]", "v_y [m/s]", "omega_d [rad/s]", "v_xd [m/s]"],
        [_C_THETA, _C_X, _C_Y, *_C_CMD], [2.0, 2.0, 2.0, 1.0, 1.0],
    )  # fmt: skip
    if "z" in sig:
        _series(rec, ENTITIES["aux"], times, sig["z"], ["z1", "z2", "z3"], [_C_THETA, _C_X, _C_Y])
    if "p_ix" in sig:
        bounds = np.column_stack([sig["p_ix"], np.full(n, icr_low), np.full(n, icr_high)])
        _series(
            rec, ENTITIES["icr_plot"], times, bounds,
            ["p_Ix [m]", "-b rear axle [m]", "a front axle [m]"],
            [_C_THETA, _C_BOUND, _C_BOUND], [2.0, 1.0, 1.0],
        )  # fmt: skip
    if "z_s" in sig:
        _series(rec, ENTITIES["zs"], times, sig["z_s"], ["z_s [m]"], [_C_X])
    if "torque" in sig:
        _series(
            rec, ENTITIES["torques"], times, sig["torque"],
            ["tau_L [N m]", "tau_R [N m]"], [_C_THETA, _C_X],
        )  # fmt: skip
    labels = [f"{i + 1} {w}" for i, w in enumerate(WHEELS)]
    if "wheel_normal" in sig:
        _series(
            rec, ENTITIES["wheels"], times, sig["wheel_normal"],
            [f"N_{lb} [N]" for lb in labels], list(_C_WHEEL),
        )  # fmt: skip
    if "mu" in sig:
        _series(
            rec, ENTITIES["wheels_mu"], times, sig["mu"], [f"mu_{lb}" for lb in labels],
            list(_C_WHEEL),
        )  # fmt: skip
    if "s" in sig:
        _series(rec, ENTITIES["scaling"], times, sig["s"], ["s"], [(0, 0, 0)])


def _log_friction_limit(rec: rr.RecordingStream, log: RunLog) -> None:
    """``plots/friction``: mu_hat, the friction the limits were read at (mu_limit) and the lowest
    true mu_i [-]; ``plots/limit``: a_max(t) and the measured |v_x omega| [m/s^2]. NaN where a
    signal does not exist (no estimate on the paper's plants, scaling off)."""
    sig = log.signals
    if "mu_hat" not in sig and "a_max" not in sig:
        return  # a log written before the estimate existed
    n = log.n
    nan = np.full(n, np.nan)
    times = rr.TimeColumn(TIMELINE, duration=np.asarray(log["t"], dtype=np.float64))
    mu_low = np.min(sig["mu"], axis=1) if "mu" in sig else nan
    _series(
        rec, ENTITIES["friction"], times,
        np.column_stack([sig.get("mu_hat", nan), sig.get("mu_limit", nan), mu_low]),
        ["mu_hat (estimate)", "mu the limits used", "lowest true mu_i"],
        [_C_THETA, _C_X, (0, 0, 0)], [2.0, 1.0, 1.0],
    )  # fmt: skip
    vxw = np.abs(log["eta"][:, 0] * log["eta"][:, 1]) if "eta" in sig else nan
    _series(
        rec, ENTITIES["limit"], times, np.column_stack([sig.get("a_max", nan), vxw]),
        ["a_max(t) [m/s^2]", "|v_x omega| [m/s^2]"], [(214, 39, 40), _C_THETA], [2.0, 1.0],
    )  # fmt: skip


def _floor_extent(log: RunLog) -> tuple[float, float, float, float]:
    xy = np.concatenate([log["q"][:, 1:3], log["q_r"][:, 1:3]])
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    if len(xy) == 0:
        xy = np.zeros((1, 2))
    lo, hi = xy.min(axis=0) - 1.0, xy.max(axis=0) + 1.0
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])


def _log_world_static(
    rec: rr.RecordingStream, log: RunLog, patches: list[dict[str, float]], floor_logged: bool
) -> None:
    if not floor_logged:
        x0, x1, y0, y1 = _floor_extent(log)
        rec.log(
            ENTITIES["floor"],
            rr.Boxes3D(
                half_sizes=[[(x1 - x0) / 2, (y1 - y0) / 2, 0.0]],
                centers=[[(x0 + x1) / 2, (y0 + y1) / 2, 0.0]],
                colors=[(60, 80, 100, 255)],
                fill_mode=rr.components.FillMode.Solid,
            ),
            static=True,
        )
    if patches:
        mus = np.array([p["mu"] for p in patches])
        shade = (80 + 175 * np.clip(mus, 0.0, 1.0)).astype(int)  # darker = more slippery
        rec.log(
            ENTITIES["patches"],
            rr.Boxes3D(
                half_sizes=[[(p["x_max"] - p["x_min"]) / 2, (p["y_max"] - p["y_min"]) / 2, 0.0]
                            for p in patches],
                centers=[[(p["x_max"] + p["x_min"]) / 2, (p["y_max"] + p["y_min"]) / 2, 0.002]
                         for p in patches],
                colors=[(int(s), int(s), 255, 160) for s in shade],
                labels=[f"mu={p['mu']:g}" for p in patches],
                fill_mode=rr.components.FillMode.Solid,
            ),
            static=True,
        )  # fmt: skip
    ref = np.asarray(log["q_r"][:, 1:3], dtype=np.float64)
    ref = ref[np.all(np.isfinite(ref), axis=1)]
    if len(ref) >= 2:
        strip = np.column_stack([ref, np.full(len(ref), 0.003)])
        rec.log(
            ENTITIES["reference"],
            rr.LineStrips3D([strip], colors=[(255, 255, 255)], radii=[0.006]),
            static=True,
        )


def line_strips_arrow(points: np.ndarray, offsets: np.ndarray) -> pa.ListArray:
    """Line strips as the Arrow array of Rerun's ``LineStrip3D`` component, built directly.

    Strip k is ``points[offsets[k]:offsets[k + 1]]`` (float32 (n, 3) [m]). The SDK's own
    conversion of a list of strips, one by one, was 60 % of a recording's time; this builds the
    same array in one go. Its Arrow type is the one the SDK produces for a strip
    (``LineStrip3DBatch(...).as_arrow_array().type``, public API), so a Rerun release that
    changes the layout changes it here too, and the test that compares this array with the
    SDK's fails loudly.
    """
    strip_type = rr.components.LineStrip3DBatch([[[0.0, 0.0, 0.0]] * 2]).as_arrow_array().type
    flat = pa.array(np.asarray(points, dtype=np.float32).reshape(-1), type=pa.float32())
    vec3 = pa.FixedSizeListArray.from_arrays(flat, type=strip_type.value_type)
    return pa.ListArray.from_arrays(pa.array(offsets, type=pa.int32()), vec3, type=strip_type)


def _log_trail(rec: rr.RecordingStream, t3: np.ndarray, xy3: np.ndarray) -> None:
    """A trail growing with time: at frame k the strip holds every TRAIL_DECIMATE-th point so far
    and then every point since the last kept one, ending at the robot's position."""
    k = len(t3)
    if k == 0:
        return
    pts = np.column_stack([xy3, np.full(k, 0.004)]).astype(np.float32)
    parts, offsets = [], [0]
    for i in range(k):
        last_kept = (i // TRAIL_DECIMATE) * TRAIL_DECIMATE
        parts.append(pts[0 : last_kept + 1 : TRAIL_DECIMATE])
        parts.append(pts[last_kept + 1 : i + 1])
        offsets.append(offsets[-1] + len(parts[-2]) + len(parts[-1]))
    strips = line_strips_arrow(np.concatenate(parts), np.asarray(offsets, dtype=np.int32))
    rec.log(
        ENTITIES["trail"],
        rr.LineStrips3D.from_fields(colors=[(255, 200, 0)], radii=[0.005]),
        static=True,
    )
    rec.send_columns(
        ENTITIES["trail"],
        indexes=[rr.TimeColumn(TIMELINE, duration=t3)],
        columns=rr.LineStrips3D.columns(strips=strips).partition(np.ones(k, dtype=np.int64)),
    )


def _log_motion(rec: rr.RecordingStream, log: RunLog, model: Any | None, rate_3d: float) -> None:
    t = np.asarray(log["t"], dtype=np.float64)
    q = np.asarray(log["q"], dtype=np.float64)
    idx = _indices_at_rate(t, rate_3d)
    sig = log.signals
    robot = ENTITIES["robot"]

    # bodies: poses over time and their geoms
    if "body_pos" in sig:
        names = list(log.meta["bodies"])
        pos_all, quat_all = sig["body_pos"], sig["body_quat"]
        attach: dict[int, str] = {}
        if model is not None:
            for name in names:
                bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
                if bid < 0:
                    raise InputError(f"recording: logged body {name!r} is not in the model")
                attach[bid] = f"{robot}/{_entity_part(name)}"
        if model is not None:
            floor, _ = _log_model_geoms(rec, model, attach)
        else:  # no geoms without a model: a box over the wheels rides on the first body
            floor = False
            _log_box_chassis(rec, log, f"{robot}/{_entity_part(names[0])}", z_offset=-0.03)
        for j, name in enumerate(names):
            p, qu = pos_all[idx, j], quat_all[idx, j]
            ok = np.all(np.isfinite(p), axis=1) & np.all(np.isfinite(qu), axis=1)
            if not np.any(ok):
                continue
            rec.send_columns(
                f"{robot}/{_entity_part(name)}",
                indexes=[rr.TimeColumn(TIMELINE, duration=t[idx[ok]])],
                columns=rr.Transform3D.columns(translation=p[ok], quaternion=_xyzw(qu[ok])),
            )
    else:
        chassis = f"{robot}/chassis"
        z0 = 0.0
        floor = False
        if model is not None:
            root = _free_root_body(model)
            chassis = f"{robot}/{_entity_part(_body_name(model, root))}"
            floor, z0 = _log_model_geoms(rec, model, {root: chassis})
        else:
            _log_box_chassis(rec, log, chassis)
        ok = np.all(np.isfinite(q[idx]), axis=1)
        if np.any(ok):
            qi = q[idx[ok]]
            rec.send_columns(
                chassis,
                indexes=[rr.TimeColumn(TIMELINE, duration=t[idx[ok]])],
                columns=rr.Transform3D.columns(
                    translation=np.column_stack([qi[:, 1], qi[:, 2], np.full(len(qi), z0)]),
                    quaternion=Rotation.from_euler("z", qi[:, :1]).as_quat(),
                ),
            )

    _log_world_static(rec, log, _patches(log.meta), floor)

    ok = np.all(np.isfinite(q[idx]), axis=1)
    _log_trail(rec, t[idx[ok]], q[idx[ok], 1:3])

    # ICR in the world: pose applied to (p_Ix, 0) while |omega| >= ICR_OMEGA_MIN
    if "p_ix" in sig and "eta" in sig:
        p_ix = np.asarray(sig["p_ix"], dtype=np.float64)[idx]
        omega = np.asarray(sig["eta"], dtype=np.float64)[idx, 0]
        qi = q[idx]
        show = (
            np.isfinite(p_ix)
            & np.isfinite(omega)
            & (np.abs(np.nan_to_num(omega)) >= ICR_OMEGA_MIN)
            & np.all(np.isfinite(qi), axis=1)
        )
        th = qi[show, 0]
        pts = np.column_stack(
            [
                qi[show, 1] + np.cos(th) * p_ix[show],
                qi[show, 2] + np.sin(th) * p_ix[show],
                np.full(int(show.sum()), 0.01),
            ]
        )
        rec.log(
            ENTITIES["icr"],
            rr.Points3D.from_fields(colors=[(255, 0, 255)], radii=[0.02], labels=["ICR"]),
            static=True,
        )
        rec.send_columns(
            ENTITIES["icr"],
            indexes=[rr.TimeColumn(TIMELINE, duration=t[idx])],
            columns=rr.Points3D.columns(positions=pts).partition(show.astype(np.int64)),
        )

    if "wheel_xy" in sig:
        wxy = np.asarray(sig["wheel_xy"], dtype=np.float64)[idx]
        okw = np.all(np.isfinite(wxy), axis=(1, 2))
        if np.any(okw):
            pts = np.concatenate([wxy[okw], np.zeros((int(okw.sum()), 4, 1))], axis=2).reshape(
                -1, 3
            )
            rec.log(
                ENTITIES["wheel_contacts"],
                rr.Points3D.from_fields(colors=list(_C_WHEEL), radii=[0.012]),
                static=True,
            )
            rec.send_columns(
                ENTITIES["wheel_contacts"],
                indexes=[rr.TimeColumn(TIMELINE, duration=t[idx[okw]])],
                columns=rr.Points3D.columns(positions=pts).partition(np.full(int(okw.sum()), 4)),
            )


def _log_box_chassis(
    rec: rr.RecordingStream, log: RunLog, entity: str, z_offset: float = 0.0
) -> None:
    """Without a model: a flat box (display height 0.04 m, ``z_offset`` [m] below or above the
    entity's origin) over the wheel contact points, found in the body frame from the first finite
    sample of ``wheel_xy`` and ``q`` (so nothing is retyped); nothing without ``wheel_xy``."""
    if "wheel_xy" not in log.signals:
        return
    q, wxy = log["q"], log["wheel_xy"]
    ok = np.flatnonzero(np.all(np.isfinite(q), axis=1) & np.all(np.isfinite(wxy), axis=(1, 2)))
    if len(ok) == 0:
        return
    i = int(ok[0])
    th, x, y = q[i]
    c, s = math.cos(th), math.sin(th)
    d = wxy[i] - np.array([x, y])
    body = np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]])
    lo, hi = body.min(axis=0), body.max(axis=0)
    rec.log(
        entity,
        rr.Boxes3D(
            half_sizes=[[(hi[0] - lo[0]) / 2, (hi[1] - lo[1]) / 2, 0.02]],
            centers=[[(hi[0] + lo[0]) / 2, (hi[1] + lo[1]) / 2, 0.03 + z_offset]],
            colors=[(204, 102, 26)],
            fill_mode=rr.components.FillMode.Solid,
        ),
        static=True,
    )


def _recording_path(path: str | Path) -> Path:
    p = Path(path)
    if p.suffix == ".rrd":
        return p
    return p / RECORDING_NAME


def write_recording(
    log: RunLog,
    path: str | Path,
    model: Any | None = None,
    rate_3d: float = 30.0,
) -> Path:
    """Write the run's Rerun recording, headless (no viewer is started).

    Args:
        log: the run log (``ssmr_mj.runlog.RunLog``); needs at least t, q, q_r; every other
            signal of ``SIGNALS`` present is logged (see the module docstring for entity paths).
        path: a run folder (the file is ``path/recording.rrd``, the folder is created) or a file
            path ending in ``.rrd``.
        model: the compiled ``mujoco.MjModel`` of the run's scene, for the floor and the robot's
            geoms; None draws a box over the wheel contacts from the log instead, on the first
            body of ``meta["bodies"]`` (the chassis) or on the pose from q.
        rate_3d: sampling rate of the 3D data (poses, trail, ICR, contacts) [Hz], > 0; the time
            series are logged at every sample.

    Returns:
        The path of the written ``.rrd`` file.

    Raises:
        InputError: a malformed log (time not increasing, missing q/q_r, inconsistent body poses,
            malformed patches), a bad rate_3d, or a logged body the model does not have.
        ModelError: no free joint in the model when the log has no body poses.
    """
    _check_log(log, rate_3d)
    if model is not None and not isinstance(model, mujoco.MjModel):
        raise InputError(f"recording: model must be a mujoco.MjModel, got {type(model).__name__}")
    out = _recording_path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    meta = log.meta
    icr_low = float(meta.get("icr_low", float("nan")))
    icr_high = float(meta.get("icr_high", float("nan")))
    has_torques = "torque" in log.signals and bool(np.any(np.isfinite(log["torque"])))

    rec = rr.RecordingStream(APP_ID, send_properties=False)
    name = f"{meta.get('scenario', 'run')} ({meta.get('plant', '?')})"
    rec.save(str(out), default_blueprint=default_blueprint(has_torques))
    rec.send_recording_name(name)
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    _log_motion(rec, log, model, float(rate_3d))
    _log_series(rec, log, icr_low, icr_high)
    _log_friction_limit(rec, log)
    rec.flush()
    rec.disconnect()
    return out


# --------------------------------------------------------------------------------------------
# viewer


def resolve_recording(path: str | Path) -> Path:
    """The ``.rrd`` file of a run folder or file path; InputError when it does not exist."""
    p = Path(path)
    f = p / RECORDING_NAME if p.is_dir() else p
    if not f.is_file():
        where = f"run folder {p} has no {RECORDING_NAME}" if p.is_dir() else f"no such file {p}"
        raise InputError(f"view: {where}")
    if f.suffix != ".rrd":
        raise InputError(f"view: {f} is not a Rerun recording (.rrd)")
    return f


def _rerun() -> list[str]:
    """The ``rerun`` executable of the rerun-sdk installed beside this interpreter (so its version
    is the one that wrote the file), or ``python -m rerun`` of this interpreter."""
    exe = Path(sys.executable).with_name("rerun.exe" if os.name == "nt" else "rerun")
    return [str(exe)] if exe.is_file() else [sys.executable, "-m", "rerun"]


def viewer_command(path: str | Path) -> list[str]:
    """The command line that opens the Rerun viewer (of the installed rerun-sdk) on a recording."""
    return [*_rerun(), str(resolve_recording(path))]


def has_display() -> bool:
    """Whether a native viewer window can open: on Linux and the BSDs, an X11 or Wayland display
    must be named (``DISPLAY`` or ``WAYLAND_DISPLAY``); other systems always have a screen."""
    if sys.platform.startswith(("linux", "freebsd", "openbsd", "netbsd")):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


def view(path: str | Path) -> int:
    """Open the Rerun viewer on a recording and wait until it closes; returns its exit code.

    ``path`` is a run folder or a ``.rrd`` file. Runs the ``rerun`` executable shipped with the
    installed rerun-sdk (its version matches the one that wrote the file).

    Raises:
        InputError: the file (or the run folder's ``recording.rrd``) does not exist.
    """
    return subprocess.run(viewer_command(path), check=False).returncode


def web_viewer_command(path: str | Path, web_port: int = 9090, grpc_port: int = 9876) -> list[str]:
    """The command line serving a recording through Rerun's web viewer on 127.0.0.1.

    ``rerun --web-viewer`` hosts the viewer's page over HTTP on ``web_port`` and the recording's
    data over gRPC on ``grpc_port``, both bound to the loopback interface only.
    """
    f = resolve_recording(path)
    ports = ["--web-viewer-port", str(web_port), "--port", str(grpc_port)]
    return [*_rerun(), "--web-viewer", "--bind", "127.0.0.1", *ports, str(f)]


def web_viewer_url(web_port: int = 9090, grpc_port: int = 9876) -> str:
    """The page of the web viewer with the recording's data source (what a browser opens)."""
    source = quote(f"rerun+http://127.0.0.1:{grpc_port}/proxy", safe="")
    return f"http://127.0.0.1:{web_port}/?url={source}"


def serve_web(
    path: str | Path, web_port: int = 9090, grpc_port: int = 9876, timeout: float = 30.0
) -> tuple[subprocess.Popen[bytes], str]:
    """Start serving a recording through Rerun's web viewer on 127.0.0.1; returns once the page
    answers (or raises), with the server's process and the URL to open.

    The caller owns the server: ``stop_web(proc)`` stops it. It runs in its own process group,
    because the ``rerun`` entry point of rerun-sdk starts the viewer binary as a child of its own;
    stopping the group stops both. Rerun's own log is kept to warnings and errors
    (``RUST_LOG=warn`` unless set), on this process's stderr.

    Raises:
        InputError: no such recording.
        OSError: the server stopped before serving (a port in use, say) or did not answer within
            ``timeout`` [s].
    """
    cmd = web_viewer_command(path, web_port, grpc_port)
    env = {**os.environ}
    env.setdefault("RUST_LOG", "warn")
    proc = subprocess.Popen(
        cmd, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, start_new_session=True
    )
    deadline = time.monotonic() + timeout
    while True:
        rc = proc.poll()
        if rc is not None:
            raise OSError(
                f"view --web: the Rerun web viewer stopped with code {rc} before serving "
                f"(ports {web_port} and {grpc_port} on 127.0.0.1 free? see --web-port, --grpc-port)"
            )
        try:
            with socket.create_connection(("127.0.0.1", web_port), timeout=0.5):
                break
        except OSError:
            if time.monotonic() > deadline:
                stop_web(proc)
                raise OSError(
                    f"view --web: the Rerun web viewer did not answer on port {web_port} "
                    f"within {timeout:g} s"
                ) from None
            time.sleep(0.1)
    return proc, web_viewer_url(web_port, grpc_port)


def stop_web(proc: subprocess.Popen[bytes], timeout: float = 10.0) -> None:
    """Stop a server started by ``serve_web``: its process group (the entry point and the viewer
    binary it started) gets SIGTERM, then SIGKILL after ``timeout`` [s]."""
    if os.name == "nt":  # no process groups to signal
        proc.terminate()
    else:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
        except ProcessLookupError:
            return
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        if os.name == "nt":
            proc.kill()
        else:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=timeout)
    if os.name != "nt":  # the viewer binary may outlive the entry point by a moment
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                os.killpg(proc.pid, 0)
            except ProcessLookupError:
                return
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGKILL)
