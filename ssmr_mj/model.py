"""Load a robot's scene, resolve its names to ids once, and read its geometry from the model.

Every robot parameter (a, b, c, r, m, I, g, the motor limits) is read from the compiled MJCF here;
nothing is retyped in Python, so any four-wheel skid-steer robot that keeps the naming contract
runs (the built-in ``models/mms/`` and ``models/husky/``, or a user's own MJCF). The contract
(``docs/robots.md``; ``RobotIds.resolve`` names every missing piece, at once, with the file):

- body ``chassis`` with the free joint ``root``; its origin is the COM of the whole robot;
- per wheel ``w`` in ``WHEELS`` = (fl, rl, rr, fr), the paper's wheels 1..4: body ``w_wheel``,
  hinge joint ``w_spin`` (positive spin rolls the robot forward), contact geom ``w_tyre`` and
  actuator ``w_motor`` driving ``w_spin``, contact sensor ``w_contact`` on ``w_tyre``;
- a keyframe ``home`` (robot at rest on the floor). Optional: the gyro ``imu_gyro`` (the friction
  estimate, ``ssmr_mj.limits``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from .errors import ModelError, NameNotFoundError
from .icr_boundary import PAPER_MU_LOW, icr_boundary_path, load_icr_boundary
from .paths import default_scene
from .plant_base import WHEELS, Geometry

#: Name of the chassis body (its origin is the robot's COM) and of its free joint.
CHASSIS_BODY = "chassis"
ROOT_JOINT = "root"
#: Name of the keyframe that holds the robot at rest on the floor.
HOME_KEY = "home"

#: Per-wheel name patterns, formatted with a name of ``WHEELS``.
WHEEL_BODY = "{}_wheel"
WHEEL_JOINT = "{}_spin"
WHEEL_GEOM = "{}_tyre"
WHEEL_ACTUATOR = "{}_motor"
WHEEL_SENSOR = "{}_contact"
#: Where the naming contract is documented (named in every message about it).
CONTRACT_DOC = "docs/robots.md"

_KIND = {
    mujoco.mjtObj.mjOBJ_BODY: "body",
    mujoco.mjtObj.mjOBJ_JOINT: "joint",
    mujoco.mjtObj.mjOBJ_GEOM: "geom",
    mujoco.mjtObj.mjOBJ_ACTUATOR: "actuator",
    mujoco.mjtObj.mjOBJ_KEY: "keyframe",
    mujoco.mjtObj.mjOBJ_SITE: "site",
    mujoco.mjtObj.mjOBJ_SENSOR: "sensor",
}


def name_to_id(model: mujoco.MjModel, obj: mujoco.mjtObj, name: str) -> int:
    """The id of the named element of kind ``obj``; NameNotFoundError naming it when absent."""
    i = mujoco.mj_name2id(model, obj, name)
    if i < 0:
        kind = _KIND.get(obj, str(obj))
        raise NameNotFoundError(f"model {model_name(model)!r} has no {kind} named {name!r}")
    return int(i)


def model_name(model: mujoco.MjModel) -> str:
    """The model's name (the ``model`` attribute of ``<mujoco>``)."""
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_MODEL, 0)
    if not name:  # MuJoCo 4 names no object of kind mjOBJ_MODEL: the first entry of ``names``
        name = bytes(model.names).split(b"\0", 1)[0].decode("utf-8", "replace")
    return name or "?"


def check_names(model: mujoco.MjModel, sensors: bool = True) -> None:
    """Every name of the naming contract is in ``model`` (``sensors``: the wheels' contact sensors
    too), else NameNotFoundError: one line naming every missing element, kind and name."""
    o = mujoco.mjtObj
    wanted = [(o.mjOBJ_BODY, CHASSIS_BODY), (o.mjOBJ_JOINT, ROOT_JOINT)]
    per_wheel = [
        (WHEEL_BODY, o.mjOBJ_BODY),
        (WHEEL_JOINT, o.mjOBJ_JOINT),
        (WHEEL_GEOM, o.mjOBJ_GEOM),
        (WHEEL_ACTUATOR, o.mjOBJ_ACTUATOR),
    ] + ([(WHEEL_SENSOR, o.mjOBJ_SENSOR)] if sensors else [])
    for pattern, obj in per_wheel:
        wanted += [(obj, pattern.format(w)) for w in WHEELS]
    wanted.append((o.mjOBJ_KEY, HOME_KEY))
    missing = [(obj, n) for obj, n in wanted if mujoco.mj_name2id(model, obj, n) < 0]
    if missing:
        what = ", ".join(f"no {_KIND[obj]} named {n!r}" for obj, n in missing)
        raise NameNotFoundError(
            f"model {model_name(model)!r} has {what} (the naming contract: {CONTRACT_DOC})"
        )


@dataclass(frozen=True)
class RobotIds:
    """The robot's element ids, resolved once; wheel arrays are in the paper's order (``WHEELS``).

    Attributes:
        chassis: chassis body id.
        root: free joint id.
        root_qpos: address of the free joint in qpos (x, y, z, qw, qx, qy, qz).
        root_dof: address of the free joint in qvel (linear world [m/s], angular body [rad/s]).
        wheel_bodies: (4,) wheel body ids.
        wheel_joints: (4,) wheel spin joint ids.
        wheel_qpos: (4,) qpos addresses of the spin joints.
        wheel_dofs: (4,) qvel addresses of the spin joints.
        wheel_geoms: (4,) contact geom ids.
        actuators: (4,) motor actuator ids.
        ctrl: (4,) addresses of the motors' inputs in data.ctrl.
        home_key: id of the keyframe ``home``.
        bodies: ids of all the robot's bodies (the chassis subtree), chassis first.
    """

    chassis: int
    root: int
    root_qpos: int
    root_dof: int
    wheel_bodies: np.ndarray
    wheel_joints: np.ndarray
    wheel_qpos: np.ndarray
    wheel_dofs: np.ndarray
    wheel_geoms: np.ndarray
    actuators: np.ndarray
    ctrl: np.ndarray
    home_key: int
    bodies: np.ndarray

    @classmethod
    def resolve(cls, model: mujoco.MjModel) -> RobotIds:
        """Resolve every name of the naming contract (module docstring, ``CONTRACT_DOC``).

        The wheels' contact sensors are the MuJoCo plant's (``ssmr_mj.plant.layout``) and are
        checked by ``load_robot``, not here.

        Raises:
            NameNotFoundError: one line naming every missing element (kind and name).
            ModelError: an element is there but is not what the contract says (the first).
        """
        o = mujoco.mjtObj
        check_names(model, sensors=False)
        chassis = name_to_id(model, o.mjOBJ_BODY, CHASSIS_BODY)
        root = name_to_id(model, o.mjOBJ_JOINT, ROOT_JOINT)
        if model.jnt_type[root] != mujoco.mjtJoint.mjJNT_FREE or model.jnt_bodyid[root] != chassis:
            raise ModelError(f"joint {ROOT_JOINT!r} must be the free joint of {CHASSIS_BODY!r}")
        bodies = [name_to_id(model, o.mjOBJ_BODY, WHEEL_BODY.format(w)) for w in WHEELS]
        joints = [name_to_id(model, o.mjOBJ_JOINT, WHEEL_JOINT.format(w)) for w in WHEELS]
        geoms = [name_to_id(model, o.mjOBJ_GEOM, WHEEL_GEOM.format(w)) for w in WHEELS]
        acts = [name_to_id(model, o.mjOBJ_ACTUATOR, WHEEL_ACTUATOR.format(w)) for w in WHEELS]
        tyres = (int(mujoco.mjtGeom.mjGEOM_SPHERE), int(mujoco.mjtGeom.mjGEOM_CYLINDER))
        for w, j, b, g, u in zip(WHEELS, joints, bodies, geoms, acts, strict=True):
            if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE or model.jnt_bodyid[j] != b:
                raise ModelError(f"joint {WHEEL_JOINT.format(w)!r} must be a hinge of its wheel")
            if model.geom_bodyid[g] != b:
                raise ModelError(f"geom {WHEEL_GEOM.format(w)!r} must belong to its wheel body")
            if int(model.geom_type[g]) not in tyres:
                raise ModelError(
                    f"geom {WHEEL_GEOM.format(w)!r} must be a sphere or a cylinder (its size[0] "
                    "is the wheel radius r)"
                )
            if (
                model.actuator_trntype[u] != mujoco.mjtTrn.mjTRN_JOINT
                or model.actuator_trnid[u, 0] != j
            ):
                raise ModelError(
                    f"actuator {WHEEL_ACTUATOR.format(w)!r} must drive joint "
                    f"{WHEEL_JOINT.format(w)!r}"
                )
            if model.actuator_ctrlnum[u] != 1:
                raise ModelError(
                    f"actuator {WHEEL_ACTUATOR.format(w)!r} must take one input "
                    f"(a torque [N m]), it takes {model.actuator_ctrlnum[u]}"
                )
        home = name_to_id(model, o.mjOBJ_KEY, HOME_KEY)
        subtree = [chassis] + [
            i for i in range(model.nbody) if i != chassis and _is_in_subtree(model, i, chassis)
        ]
        return cls(
            chassis=chassis,
            root=root,
            root_qpos=int(model.jnt_qposadr[root]),
            root_dof=int(model.jnt_dofadr[root]),
            wheel_bodies=np.array(bodies, dtype=np.intp),
            wheel_joints=np.array(joints, dtype=np.intp),
            wheel_qpos=np.array([model.jnt_qposadr[j] for j in joints], dtype=np.intp),
            wheel_dofs=np.array([model.jnt_dofadr[j] for j in joints], dtype=np.intp),
            wheel_geoms=np.array(geoms, dtype=np.intp),
            actuators=np.array(acts, dtype=np.intp),
            ctrl=np.array([model.actuator_ctrladr[u] for u in acts], dtype=np.intp),
            home_key=home,
            bodies=np.array(subtree, dtype=np.intp),
        )

    def body_names(self, model: mujoco.MjModel) -> tuple[str, ...]:
        """Names of ``bodies`` in the same order."""
        body = mujoco.mjtObj.mjOBJ_BODY
        return tuple(mujoco.mj_id2name(model, body, int(i)) for i in self.bodies)


def _is_in_subtree(model: mujoco.MjModel, body: int, root: int) -> bool:
    while body > 0:
        if body == root:
            return True
        body = int(model.body_parentid[body])
    return False


def load_model(scene: str | Path | None = None) -> mujoco.MjModel:
    """Compile an MJCF scene (default ``paths.default_scene()``) and check its naming contract.

    Raises:
        ModelError: the file is missing or malformed (message has the path and MuJoCo's text),
            or the scene lacks the chassis, the four wheels, their motors or the ``home`` key
            (NameNotFoundError, a ModelError, naming the missing element).
    """
    return load_robot(scene)[0]


def load_robot(scene: str | Path | None = None) -> tuple[mujoco.MjModel, RobotIds]:
    """``load_model(scene)`` and the robot's ids it resolved to check the naming contract.

    Raises:
        ModelError: as ``load_model``.
    """
    path = Path(default_scene() if scene is None else scene)
    if not path.is_file():
        raise ModelError(f"model file not found: {path}")
    try:
        model = mujoco.MjModel.from_xml_path(str(path))
    except (ValueError, RuntimeError) as exc:
        msg = " ".join(str(exc).split())
        raise ModelError(f"cannot load model {path}: {msg}") from None
    try:
        check_names(model)  # every missing name at once, the contact sensors too
        ids = RobotIds.resolve(model)
    except NameNotFoundError as exc:
        raise NameNotFoundError(f"{path}: {exc}") from None
    except ModelError as exc:
        raise ModelError(f"{path}: {exc}") from None
    return model, ids


def home_data(model: mujoco.MjModel, ids: RobotIds | None = None) -> mujoco.MjData:
    """A fresh MjData at the keyframe ``home`` with positions computed (mj_forward)."""
    ids = RobotIds.resolve(model) if ids is None else ids
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, ids.home_key)
    mujoco.mj_forward(model, data)
    return data


def wheel_centres_body(
    model: mujoco.MjModel, ids: RobotIds | None = None, data: mujoco.MjData | None = None
) -> np.ndarray:
    """(4, 3) wheel centres [m] in the chassis frame at ``home``, paper order (``data``: the
    model's ``home_data``, built here when not given)."""
    ids = RobotIds.resolve(model) if ids is None else ids
    data = home_data(model, ids) if data is None else data
    rot = data.xmat[ids.chassis].reshape(3, 3)
    return (data.xpos[ids.wheel_bodies] - data.xpos[ids.chassis]) @ rot


def yaw_inertia(
    model: mujoco.MjModel, ids: RobotIds | None = None, data: mujoco.MjData | None = None
) -> float:
    """Yaw inertia I [kg m^2] of the whole robot about the vertical axis through its COM at home
    (``data``: the model's ``home_data``, built here when not given)."""
    ids = RobotIds.resolve(model) if ids is None else ids
    data = home_data(model, ids) if data is None else data
    com = data.subtree_com[ids.chassis]
    total = 0.0
    for b in ids.bodies:
        rot = data.ximat[b].reshape(3, 3)
        inertia_world = rot @ np.diag(model.body_inertia[b]) @ rot.T
        d = data.xipos[b] - com
        total += inertia_world[2, 2] + model.body_mass[b] * (d[0] ** 2 + d[1] ** 2)
    return float(total)


def wheel_speed_limit(model: mujoco.MjModel, actuator: int) -> float:
    """No-load speed [rad/s] of a wheel motor, where the motor's torque falls to zero.

    For a ``dcmotor`` whose driver voltage is clamped to Vmax: Vmax / K, with the motor constant
    K = gainprm[1] and Vmax = gainprm[7] of the compiled actuator (the controller's sixth value).
    For a plain motor on a damped joint: tau_max / damping.
    """
    if model.actuator_gaintype[actuator] == mujoco.mjtGain.mjGAIN_DCMOTOR:
        k, vmax = (
            float(model.actuator_gainprm[actuator, 1]),
            float(model.actuator_gainprm[actuator, 7]),
        )
        if k > 0 and vmax > 0:
            return vmax / k
    joint = int(model.actuator_trnid[actuator, 0])
    damping = float(model.dof_damping[model.jnt_dofadr[joint]]) + float(
        model.actuator_damping[actuator]
    )
    if damping > 0:
        return float(model.actuator_ctrlrange[actuator, 1]) / damping
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, actuator)
    raise ModelError(f"actuator {name!r} has no speed limit (no dcmotor Vmax, no joint damping)")


def wheel_spin_inertia(model: mujoco.MjModel, body: int, dof: int) -> float:
    """The spin inertia [kg m^2] of a wheel about its hinge: the body's inertia about the joint
    axis plus the joint's armature (the motor's reflected rotor inertia)."""
    jnt = int(model.dof_jntid[dof])
    axis = np.asarray(model.jnt_axis[jnt], dtype=float)
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, model.body_iquat[body])
    a = rot.reshape(3, 3).T @ axis  # the axis in the body's principal frame
    return float(a @ (np.asarray(model.body_inertia[body]) * a) + model.dof_armature[dof])


def read_geometry(model: mujoco.MjModel, ids: RobotIds | None = None) -> Geometry:
    """The robot's Geometry read from the compiled model (nothing retyped); ``ids`` its resolved
    names (resolved here when not given). One ``home_data`` serves the wheel centres and I.

    a, b: mean body-frame x of the front (fl, fr) and minus that of the rear (rl, rr) wheel
    centres; c: mean |y| of the wheel centres; r: radius of the tyre geoms; m: mass of the chassis
    subtree; I: yaw inertia about the COM; g: |opt.gravity|; tau_max: motor ctrlrange;
    wheel_speed_max: the motors' no-load speed (``wheel_speed_limit``).

    Raises:
        ModelError: the wheels are not placed as the paper's (front pair at one x, rear pair at
            one x, left at +y), or the four wheels' radii or motors differ.
    """
    ids = RobotIds.resolve(model) if ids is None else ids
    home = home_data(model, ids)
    p = wheel_centres_body(model, ids, home)
    fl, rl, rr, fr = p
    tol = 1e-6
    if abs(fl[0] - fr[0]) > tol or abs(rl[0] - rr[0]) > tol:
        raise ModelError("front wheels (fl, fr) and rear wheels (rl, rr) must share an axle x")
    if not (fl[1] > 0 and rl[1] > 0 and rr[1] < 0 and fr[1] < 0 and fl[0] > 0 and rl[0] < 0):
        raise ModelError("wheels must sit fl (+x, +y), rl (-x, +y), rr (-x, -y), fr (+x, -y)")
    c_all = np.abs(p[:, 1])
    if np.ptp(c_all) > tol:
        raise ModelError(f"wheel half tracks differ: |y| = {c_all.round(6).tolist()} m")
    radii = model.geom_size[ids.wheel_geoms, 0]
    if np.ptp(radii) > 0:
        raise ModelError(f"wheel radii differ: {radii.tolist()} m")
    ranges = model.actuator_ctrlrange[ids.actuators]
    if np.ptp(ranges[:, 1]) > 0 or np.any(ranges[:, 0] != -ranges[:, 1]):
        raise ModelError(f"wheel motors need one symmetric ctrlrange, got {ranges.tolist()}")
    speeds = [wheel_speed_limit(model, int(u)) for u in ids.actuators]
    if np.ptp(speeds) > 0:
        raise ModelError(f"wheel motors' speed limits differ: {speeds} rad/s")
    return Geometry(
        a=float(0.5 * (fl[0] + fr[0])),
        b=float(-0.5 * (rl[0] + rr[0])),
        c=float(np.mean(c_all)),
        r=float(radii[0]),
        m=float(model.body_subtreemass[ids.chassis]),
        I=yaw_inertia(model, ids, home),
        g=float(np.linalg.norm(model.opt.gravity)),
        tau_max=float(ranges[0, 1]),
        wheel_speed_max=float(speeds[0]),
    )


def model_mu(model: mujoco.MjModel, ids: RobotIds | None = None) -> float:
    """The MJCF's wheel friction coefficient mu [-]: the sliding friction of wheel 1's geom (the
    runner's mu where no schedule gives one, and the terrain's default).

    Args:
        model: the compiled robot.
        ids: its resolved names (default: resolved here).
    """
    ids = RobotIds.resolve(model) if ids is None else ids
    return float(model.geom_friction[int(ids.wheel_geoms[0]), 0])


def load_geometry(scene: str | Path | None = None) -> Geometry:
    """``read_geometry(load_model(scene))``: the robot's parameters from a scene file."""
    return read_geometry(*load_robot(scene))


def measured_vx_omega_limit(scene: str | Path | None = None) -> float | None:
    """The model's measured ICR limit on |v_x omega| [m/s^2], or None if its model has no table.

    The conservative boundary at the paper's lowest friction (``PAPER_MU_LOW`` = 0.4) of the
    robot's ICR boundary table (``ssmr_mj.icr_boundary``: a built-in robot's shipped table, or
    ``icr_boundary.csv`` beside a user's MJCF; ``studies/stability_boundary.py`` measures it):
    the lowest |v_x omega| over the measured radii and turning directions at which p_Ix leaves
    the wheelbase [-b, a] on steady circles.
    MuJoCo's soft friction is not the ideal Coulomb law, so on the MuJoCo plant this, not the
    friction bound (13), is what velocity scaling must respect.

    Args:
        scene: the scene file (default ``paths.default_scene()``); its robot's table is found by
            ``icr_boundary_path``.
    Raises:
        ModelError: the table is there but malformed (the message names the file).
    """
    if isinstance(scene, mujoco.MjModel):  # the signature before the table: say what changed
        raise TypeError(
            "measured_vx_omega_limit takes the scene file, not a compiled model: the ICR "
            "boundary table sits beside the robot's MJCF"
        )
    table = icr_boundary_path(scene)
    if table is None:
        return None
    return float(load_icr_boundary(table).a_max(PAPER_MU_LOW))
