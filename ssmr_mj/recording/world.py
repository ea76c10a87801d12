"""The 3D world over time: the robot's bodies (or the chassis placed from q), the floor and its
patches, the reference path, the trail, the ICR and the wheel contacts."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np
import pyarrow as pa
import rerun as rr
from scipy.spatial.transform import Rotation

from ..errors import InputError
from ..friction import Patch
from ..metrics import is_turning
from ..runlog import RunLog
from .entities import _C_WHEEL, ENTITIES, TIMELINE
from .geometry import _body_name, _free_root_body, _log_model_geoms, _xyzw, entity_part

#: The trail's full history is kept at every TRAIL_DECIMATE-th 3D frame, the newest part at every
#: 3D frame, so its size grows linearly, not quadratically, with the run's length.
TRAIL_DECIMATE = 6


def _indices_at_rate(t: np.ndarray, rate: float) -> np.ndarray:
    """Indices of the first samples at or after t0 + k / rate, plus the last sample."""
    if len(t) == 0:
        return np.zeros(0, dtype=np.int64)
    grid = np.arange(t[0], t[-1], 1.0 / rate)
    idx = np.searchsorted(t, grid - 1e-12 * max(1.0, abs(t[-1])), side="left")
    idx = np.unique(np.append(idx[idx < len(t)], len(t) - 1))
    return idx.astype(np.int64)


def _floor_extent(log: RunLog) -> tuple[float, float, float, float]:
    xy = np.concatenate([log["q"][:, 1:3], log["q_r"][:, 1:3]])
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    if len(xy) == 0:
        xy = np.zeros((1, 2))
    lo, hi = xy.min(axis=0) - 1.0, xy.max(axis=0) + 1.0
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])


def _log_world_static(
    rec: rr.RecordingStream, log: RunLog, patches: Sequence[Patch], floor_logged: bool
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
        mus = np.array([p.mu for p in patches])
        shade = (80 + 175 * np.clip(mus, 0.0, 1.0)).astype(int)  # darker = more slippery
        rec.log(
            ENTITIES["patches"],
            rr.Boxes3D(
                half_sizes=[[(p.x_max - p.x_min) / 2, (p.y_max - p.y_min) / 2, 0.0]
                            for p in patches],
                centers=[[(p.x_max + p.x_min) / 2, (p.y_max + p.y_min) / 2, 0.002]
                         for p in patches],
                colors=[(int(s), int(s), 255, 160) for s in shade],
                labels=[f"mu={p.mu:g}" for p in patches],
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


def log_motion(
    rec: rr.RecordingStream,
    log: RunLog,
    model: Any | None,
    rate_3d: float,
    patches: Sequence[Patch] = (),
) -> None:
    """Log the 3D world of ``log`` (see ``ssmr_mj.recording``), its patches on the floor."""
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
                attach[bid] = f"{robot}/{entity_part(name)}"
        if model is not None:
            floor, _ = _log_model_geoms(rec, model, attach)
        else:  # no geoms without a model: a box over the wheels rides on the first body
            floor = False
            _log_box_chassis(rec, log, f"{robot}/{entity_part(names[0])}", z_offset=-0.03)
        for j, name in enumerate(names):
            p, qu = pos_all[idx, j], quat_all[idx, j]
            ok = np.all(np.isfinite(p), axis=1) & np.all(np.isfinite(qu), axis=1)
            if not np.any(ok):
                continue
            rec.send_columns(
                f"{robot}/{entity_part(name)}",
                indexes=[rr.TimeColumn(TIMELINE, duration=t[idx[ok]])],
                columns=rr.Transform3D.columns(translation=p[ok], quaternion=_xyzw(qu[ok])),
            )
    else:
        chassis = f"{robot}/chassis"
        z0 = 0.0
        floor = False
        if model is not None:
            root = _free_root_body(model)
            chassis = f"{robot}/{entity_part(_body_name(model, root))}"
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

    _log_world_static(rec, log, patches, floor)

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
            & is_turning(np.nan_to_num(omega))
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
