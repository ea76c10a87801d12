"""The MJCF model: it compiles, is fully named, and its physics matches the parameter table."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from ssmr_mj.errors import ModelError, NameNotFoundError
from ssmr_mj.model import RobotIds, home_data, load_geometry, load_model, read_geometry
from ssmr_mj.paths import default_scene, models_dir
from ssmr_mj.plant import MujocoPlant

SCENES = sorted((models_dir() / "mms").glob("scene*.xml"))

#: The parameter table of models/mms/README.md (paper or assumed values, not results).
TABLE = {
    "a": 0.075,
    "b": 0.075,
    "c": 0.125,
    "r": 0.0625,
    "m": 14.0,
    "g": 9.81,
    "tau_max": 4.0,
    "wheel_speed_max": 15.0,
}


@pytest.mark.parametrize("scene", SCENES, ids=lambda p: p.name)
def test_scene_steps_under_random_torques_without_warning(scene: Path) -> None:
    plant = MujocoPlant(scene)
    rng = np.random.default_rng(7)
    lim = plant.geometry.tau_max
    for _ in range(40):  # 2 s, a new random torque every 50 ms
        plant.set_wheel_torques(rng.uniform(-lim, lim, 4))
        plant.step(50)  # raises SimulationError on any MuJoCo warning
    assert not plant.data.warning[:, 1].any()  # (lastinfo, number) of each warning kind
    assert abs(plant.time - 2.0) < 1e-9


@pytest.mark.parametrize("scene", SCENES, ids=lambda p: p.name)
def test_every_element_is_named(scene: Path) -> None:
    m = load_model(scene)
    o = mujoco.mjtObj
    for obj, count, first in [
        (o.mjOBJ_BODY, m.nbody, 1),  # body 0 is the world
        (o.mjOBJ_JOINT, m.njnt, 0),
        (o.mjOBJ_GEOM, m.ngeom, 0),
        (o.mjOBJ_ACTUATOR, m.nu, 0),
        (o.mjOBJ_SITE, m.nsite, 0),
    ]:
        for i in range(first, count):
            assert mujoco.mj_id2name(m, obj, i), f"{obj.name} {i} has no name in {scene.name}"


def test_geometry_equals_table(geometry) -> None:
    for key, value in TABLE.items():
        assert getattr(geometry, key) == pytest.approx(value, rel=1e-9), key
    assert geometry.c > geometry.a  # the robot can turn in place
    assert 2 * geometry.r < geometry.a + geometry.b


def test_wheels_in_paper_order(geometry) -> None:
    m = load_model()
    ids = RobotIds.resolve(m)
    d = home_data(m, ids)
    rel = d.xpos[ids.wheel_bodies] - d.xpos[ids.chassis]
    np.testing.assert_allclose(rel[:, 0], geometry.wheel_x, atol=1e-12)
    np.testing.assert_allclose(rel[:, 1], geometry.wheel_y, atol=1e-12)


def test_mass_and_com_at_chassis_origin() -> None:
    m = load_model()
    ids = RobotIds.resolve(m)
    d = home_data(m, ids)
    assert m.body_subtreemass[ids.chassis] == pytest.approx(14.0, rel=1e-12)
    # the chassis subtree is the whole robot: every body but the world belongs to it
    assert sorted(ids.bodies.tolist()) == list(range(1, m.nbody))
    np.testing.assert_allclose(d.subtree_com[ids.chassis], d.xpos[ids.chassis], atol=1e-12)


def test_yaw_inertia_by_angular_acceleration(geometry) -> None:
    """A pure yaw torque on the floating robot (no gravity, no contact) gives alpha = T / I."""
    m = load_model()
    ids = RobotIds.resolve(m)
    m.opt.gravity[:] = 0.0
    d = home_data(m, ids)
    d.qpos[ids.root_qpos + 2] = 1.0  # far above the floor
    torque = 0.37
    d.xfrc_applied[ids.chassis, 5] = torque
    mujoco.mj_forward(m, d)
    assert d.ncon == 0
    alpha = d.qacc[ids.root_dof + 5]
    assert torque / alpha == pytest.approx(geometry.I, rel=1e-9)
    # box chassis plus four wheel spheres on parallel axes, from the model's own masses
    assert geometry.I > m.body_inertia[ids.chassis, 2]


def test_motor_torque_falls_linearly_to_zero_at_wheel_speed_max(geometry) -> None:
    """Full command: delivered torque = tau_max (1 - w / w_max), none at w_max (back-EMF)."""
    m = load_model()
    ids = RobotIds.resolve(m)
    d = home_data(m, ids)
    wmax, tmax = geometry.wheel_speed_max, geometry.tau_max
    d.ctrl[ids.ctrl] = tmax
    for w in np.linspace(0.0, wmax, 7):
        d.qvel[ids.wheel_dofs] = w
        mujoco.mj_forward(m, d)
        expected = tmax * (1 - w / wmax)
        np.testing.assert_allclose(d.actuator_force[ids.actuators], expected, atol=1e-9)
    # below the voltage limit the command is delivered exactly, in both directions
    d.qvel[ids.wheel_dofs] = 0.5 * wmax
    for cmd in (-tmax, -1.0, 0.3, 0.5 * tmax):
        d.ctrl[ids.ctrl] = cmd
        mujoco.mj_forward(m, d)
        np.testing.assert_allclose(d.actuator_force[ids.actuators], cmd, atol=1e-9)


def test_free_wheels_spin_up_to_wheel_speed_max_and_never_beyond(geometry) -> None:
    model = load_model()
    model.opt.gravity[:] = 0.0
    plant = MujocoPlant(model)  # the plant's simulation is a copy of the model, made here
    plant.data.qpos[plant.ids.root_qpos + 2] = 1.0  # in the air: the wheels spin freely
    plant.set_wheel_torques(np.full(4, geometry.tau_max))
    speeds = []
    for _ in range(300):
        plant.step(5)
        speeds.append(plant.data.qvel[plant.ids.wheel_dofs].copy())
    speeds = np.array(speeds)
    assert np.all(speeds <= geometry.wheel_speed_max + 1e-9)
    np.testing.assert_allclose(speeds[-1], geometry.wheel_speed_max, rtol=1e-3)


def test_wheel_friction_wins_over_floor() -> None:
    plant = MujocoPlant()
    floor = mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    assert plant.model.geom_friction[floor, 0] != pytest.approx(0.35)
    plant.set_friction([0.35, 0.5, 0.6, 0.9])
    plant.step(2)
    d = plant.mjdata()
    got = {}
    for i in range(d.ncon):
        g1, g2 = d.contact.geom[i]
        for k, g in enumerate(plant.ids.wheel_geoms):
            if g in (g1, g2):
                got[k] = d.contact.friction[i, 0]
    assert got == {0: 0.35, 1: 0.5, 2: 0.6, 3: 0.9}


def test_load_geometry_default_is_default_scene() -> None:
    assert load_geometry() == load_geometry(default_scene())
    assert read_geometry(load_model()) == load_geometry()


# ---------------------------------------------------------------- bad input
def test_missing_file_is_model_error(tmp_path: Path) -> None:
    path = tmp_path / "nope.xml"
    with pytest.raises(ModelError, match=r"not found.*nope\.xml"):
        load_model(path)


def test_malformed_xml_is_model_error_with_mujoco_message(tmp_path: Path) -> None:
    path = tmp_path / "bad.xml"
    path.write_text("<mujoco><worldbody><body name='x'></worldbody></mujoco>")
    with pytest.raises(ModelError, match=r"bad.xml") as info:
        load_model(path)
    assert "\n" not in str(info.value)
    assert "XML" in str(info.value) or "xml" in str(info.value)


def test_scene_without_wheels_names_the_missing_element(tmp_path: Path) -> None:
    path = tmp_path / "nowheels.xml"
    path.write_text(
        "<mujoco model='bare'><worldbody><body name='chassis' pos='0 0 0.1'>"
        "<freejoint name='root'/><geom type='box' size='0.1 0.1 0.05'/></body>"
        "</worldbody></mujoco>"
    )
    with pytest.raises(NameNotFoundError, match=r"fl_wheel") as info:
        load_model(path)
    assert isinstance(info.value, ModelError)
    assert "nowheels.xml" in str(info.value)


def test_scene_without_motors_names_the_missing_actuator(tmp_path: Path) -> None:
    text = (models_dir() / "mms" / "mms.xml").read_text()
    cut = text[: text.index("<actuator>")] + text[text.index("</actuator>") + len("</actuator>") :]
    path = tmp_path / "nomotors.xml"
    path.write_text(cut)
    with pytest.raises(NameNotFoundError, match=r"actuator named 'fl_motor'"):
        load_model(path)


def test_wheel_speed_limit_read_from_motor_not_retyped(tmp_path: Path) -> None:
    """Change the motor's Vmax in the MJCF: wheel_speed_max follows (Vmax / K)."""
    text = (models_dir() / "mms" / "mms.xml").read_text()
    assert 'controller="0 0 0 0 0 12"' in text
    path = tmp_path / "slow.xml"
    path.write_text(text.replace('controller="0 0 0 0 0 12"', 'controller="0 0 0 0 0 6"'))
    g = read_geometry(load_model(path))
    assert g.wheel_speed_max == pytest.approx(7.5, rel=1e-12)
    assert not math.isclose(g.wheel_speed_max, load_geometry().wheel_speed_max)


#: The sensors of the naming contract: per wheel a contact-force sensor, and the IMU.
SENSORS = ("fl_contact", "rl_contact", "rr_contact", "fr_contact", "imu_gyro", "imu_accel")


def _turning_run(model: mujoco.MjModel, steps: int = 3000):
    """Yield (data, step) along a run of random side torques, a new pair every 0.2 s."""
    ids = RobotIds.resolve(model)
    data = home_data(model, ids)
    rng = np.random.default_rng(3)
    for k in range(steps):
        if k % 200 == 0:
            tl, tr = rng.uniform(-3.0, 3.0, 2)
            data.ctrl[ids.ctrl] = (tl, tl, tr, tr)
        mujoco.mj_step(model, data)
        yield data, k


def test_sensors_are_read_outs_only() -> None:
    """The sensors do not act on the dynamics: state bit-identical with them removed."""
    with_sensors = load_model()
    spec = mujoco.MjSpec.from_file(str(default_scene()))
    assert sorted(s.name for s in spec.sensors) == sorted(SENSORS)
    for s in list(spec.sensors):
        spec.delete(s)
    without = spec.compile()
    assert without.nsensor == 0
    runs = [
        [np.concatenate([d.qpos, d.qvel]).copy() for d, _ in _turning_run(m)]
        for m in (with_sensors, without)
    ]
    np.testing.assert_array_equal(np.array(runs[0]), np.array(runs[1]))


def test_contact_sensor_is_the_wheel_normal_force() -> None:
    """-z of each wheel's contact sensor is the sum of its contacts' normal forces, every step."""
    model = load_model()
    ids = RobotIds.resolve(model)
    adr = [int(model.sensor_adr[model.sensor(f"{w}_contact").id]) for w in ("fl", "rl", "rr", "fr")]
    geom_wheel = {int(g): i for i, g in enumerate(ids.wheel_geoms)}
    f6 = np.zeros(6)
    for d, _ in _turning_run(model, 2000):
        expected = np.zeros(4)
        for c in range(d.ncon):
            g1, g2 = int(d.contact.geom[c, 0]), int(d.contact.geom[c, 1])
            w = geom_wheel.get(g1, geom_wheel.get(g2))
            if w is not None:
                mujoco.mj_contactForce(model, d, c, f6)
                expected[w] += f6[0]
        got = -np.array([d.sensordata[a + 2] for a in adr])
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-9)
    assert expected.min() > 1.0  # the run ends with every wheel load-bearing
