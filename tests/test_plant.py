"""The MuJoCo plant: statics, straight drive, turning, constraint (5), measurement identities."""

from __future__ import annotations

import math

import mujoco
import mujoco.batch
import numpy as np
import pytest

from ssmr_mj.controllers.se2 import wrap_angle
from ssmr_mj.errors import InputError, SimulationError
from ssmr_mj.friction import wheel_points
from ssmr_mj.model import RobotIds, load_model
from ssmr_mj.paths import default_scene
from ssmr_mj.plant import MujocoBatchPlant, MujocoPlant, yaw_increment
from ssmr_mj.plant_base import BatchPlant, Plant, measurement_buffers


def _hold_wheel_speeds(plant: MujocoPlant, w_left: float, w_right: float, steps: int):
    """Drive with a proportional wheel-speed loop (a test harness, not the torque layer).

    Yields the Measurement after every physics step.
    """
    target = np.array([w_left, w_left, w_right, w_right])
    lim = plant.geometry.tau_max
    dofs = plant.ids.wheel_dofs
    for _ in range(steps):
        err = target - plant.data.qvel[dofs]
        plant.set_wheel_torques(np.clip(2.0 * err, -lim, lim))
        plant.step()
        yield plant.measure()


def test_is_a_plant(plant: MujocoPlant) -> None:
    assert isinstance(plant, Plant)
    assert plant.input_kind == "torque"
    assert plant.dt == plant.model.opt.timestep == pytest.approx(1e-3)


def test_rest_loads_and_no_creep(plant: MujocoPlant, geometry) -> None:
    m0 = plant.measure()
    np.testing.assert_allclose(m0.normal_force, geometry.m * geometry.g / 4, rtol=0.01)
    np.testing.assert_allclose(m0.normal_force, geometry.static_loads, rtol=0.01)
    xy0 = plant.data.xpos[plant.ids.chassis, :2].copy()
    plant.step(10_000)  # 10 s
    m1 = plant.measure()
    assert np.linalg.norm(plant.data.xpos[plant.ids.chassis, :2] - xy0) < 1e-3
    assert abs(m1.q[0]) < 1e-6
    np.testing.assert_allclose(m1.normal_force, geometry.m * geometry.g / 4, rtol=0.01)
    # the four normal forces carry the whole weight
    assert m1.normal_force.sum() == pytest.approx(geometry.m * geometry.g, rel=1e-3)


def test_equal_torques_drive_straight(plant: MujocoPlant, geometry) -> None:
    plant.set_torques(1.0, 1.0)
    speeds = []
    for _ in range(100):  # 5 s
        plant.step(50)
        me = plant.measure()
        speeds.append(me.wheel_speed)
        assert abs(me.q[0]) < 0.01
        assert abs(me.q[2]) < 1e-3
    assert me.q[1] > 1.0  # it went forward
    assert me.eta[1] > 0
    # the motor's speed limit is physics: no wheel ever exceeds it
    assert np.max(np.abs(speeds)) <= geometry.wheel_speed_max * (1 + 1e-6)


def test_opposite_torques_turn_on_the_spot(plant: MujocoPlant, geometry) -> None:
    plant.set_torques(-2.0, 2.0)  # right side forward: counter-clockwise
    plant.step(1000)
    xy0 = plant.data.xpos[plant.ids.chassis, :2].copy()
    pix = []
    for _ in range(200):  # 2 s
        plant.step(10)
        me = plant.measure()
        pix.append(me.p_ix)
        assert me.eta[0] > 0.5
    assert np.max(np.abs(pix)) < 0.01 * geometry.a  # a = b: the ICR sits at the COM
    assert np.linalg.norm(plant.data.xpos[plant.ids.chassis, :2] - xy0) < 1e-3


def test_theta_is_continuous_and_matches_mujoco_yaw(plant: MujocoPlant) -> None:
    plant.set_torques(-4.0, 4.0)
    integral = 0.0
    for _ in range(3000):
        plant.step()
        me = plant.measure()
        # semi-implicit Euler: the pose advances with the velocity at the end of the step
        integral += me.eta[0] * plant.dt
        quat = plant.data.xquat[plant.ids.chassis]
        yaw = math.atan2(
            2 * (quat[0] * quat[3] + quat[1] * quat[2]), 1 - 2 * (quat[2] ** 2 + quat[3] ** 2)
        )
        assert math.cos(me.q[0]) == pytest.approx(math.cos(yaw), abs=1e-12)
        assert math.sin(me.q[0]) == pytest.approx(math.sin(yaw), abs=1e-12)
    assert me.q[0] > 2 * math.pi  # more than a full turn, not wrapped
    assert me.q[0] == pytest.approx(integral, abs=1e-6)  # theta = integral of omega


def test_constraint_5_and_contact_velocities_along_a_turning_run(geometry) -> None:
    """A(q, p_Ix) q-dot = 0 with MuJoCo's q-dot; v_yi and slip equal MuJoCo's point velocities."""
    plant = MujocoPlant()
    m, ids = plant.model, plant.ids
    jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    n_checked = 0
    for k, me in enumerate(_hold_wheel_speeds(plant, 4.0, 12.0, 2000)):
        d = plant.mjdata()  # the robot's full MjData (contacts, frames) after the step
        theta = me.q[0]
        if math.isnan(me.p_ix):  # omega ~ 0 only while starting
            assert k < 5
            continue
        # world angular velocity z from MuJoCo (cvel rows: angular then linear, world frame)
        mujoco.mj_comVel(m, d)
        qdot = np.array([d.cvel[ids.chassis, 2], *d.qvel[ids.root_dof : ids.root_dof + 2]])
        A = np.array([me.p_ix, -math.sin(theta), math.cos(theta)])
        assert abs(A @ qdot) < 1e-9
        assert me.eta[0] == pytest.approx(qdot[0], abs=1e-12)
        if k < 300:  # let the launch transient pass before comparing point velocities
            continue
        hx = np.array([math.cos(theta), math.sin(theta), 0.0])
        hy = np.array([-math.sin(theta), math.cos(theta), 0.0])
        for i in range(d.ncon):
            g1, g2 = d.contact.geom[i]
            w = np.flatnonzero((ids.wheel_geoms == g1) | (ids.wheel_geoms == g2))
            if w.size == 0:
                continue
            w = int(w[0])
            # chassis-fixed point at the contact: lateral velocity v_y + omega x_i
            mujoco.mj_jac(m, d, jacp, jacr, d.contact.pos[i], ids.chassis)
            assert jacp @ d.qvel @ hy == pytest.approx(me.v_yi[w], abs=1e-3)
            # wheel material point at the contact: longitudinal velocity v_xi - r w = -slip
            # (MuJoCo's contact point sits mid-penetration, below r by < 1 mm: tolerance w * 1 mm)
            mujoco.mj_jac(m, d, jacp, jacr, d.contact.pos[i], ids.wheel_bodies[w])
            tol = 1e-3 * abs(me.wheel_speed[w]) + 1e-4
            assert -(jacp @ d.qvel @ hx) == pytest.approx(me.slip[w], abs=tol)
            n_checked += 1
    assert n_checked >= 4 * 1600
    assert me.eta[0] > 0.5 and me.eta[1] > 0.2  # it was really turning while driving
    assert abs(me.eta[2]) > 1e-3  # and skidding sideways


@pytest.mark.parametrize(
    ("mu", "w_left", "w_right"),
    [(0.7, -12.0, 12.0), (0.4, -12.0, 12.0), (0.7, 4.0, 12.0), (0.4, 8.0, 14.0), (1.0, 4.0, 12.0)],
)
def test_wheels_stay_load_bearing_while_turning(mu: float, w_left: float, w_right: float) -> None:
    plant = MujocoPlant()
    plant.set_friction(mu)
    normals, eta = [], []
    for me in _hold_wheel_speeds(plant, w_left, w_right, 2500):
        normals.append(me.normal_force)
        eta.append(me.eta)
    normals, eta = np.array(normals), np.array(eta)
    fraction = (normals > 1.0).mean(axis=0)
    assert np.all(fraction >= 0.95), fraction
    # it really turned: on the spot (v_x ~ 0) or on a circle within |v_x omega| <= 1 m/s^2
    assert np.all(eta[-1000:, 0] > 0.3)
    assert np.max(np.abs(eta[:, 0] * eta[:, 1])) <= 1.0
    if w_left == -w_right:
        assert np.max(np.abs(eta[-1000:, 1])) < 1e-3
    else:
        assert np.all(eta[-1000:, 1] > 0.2)


def test_batch_set_friction_array_writes_the_wheel_geoms_or_nothing() -> None:
    # the per-tick path (an (N, 4) float64 array, one kernel): each robot's own wheel friction in
    # its own model, no other geom or coefficient touched; a bad value refuses the whole call
    plant = MujocoBatchPlant(n=3)
    geoms = plant.ids.wheel_geoms
    before = plant.batch.expand("geom_friction").copy()
    mu = np.array([[0.4, 0.5, 0.6, 0.7], [0.8, 0.9, 1.0, 1.1], [0.45, 0.55, 0.65, 0.75]])
    plant.set_friction(mu)
    after = plant.batch.expand("geom_friction")
    np.testing.assert_array_equal(plant.friction(), mu)
    np.testing.assert_array_equal(after[:, geoms, 0], mu)
    others = np.ones(after.shape, dtype=bool)
    others[:, geoms, 0] = False
    np.testing.assert_array_equal(after[others], before[others])
    for bad, where in ((0.0, r"mu\[2\] \(wheel 3\) of robot 1"), (np.nan, r"mu\[2\] \(wheel 3\)")):
        wrong = mu[::-1].copy()
        wrong[1, 2] = bad
        with pytest.raises(InputError, match=where):
            plant.set_friction(wrong)
        np.testing.assert_array_equal(plant.friction(), mu)  # nothing was written


def test_friction_change_acts_on_next_step() -> None:
    a, b = MujocoPlant(), MujocoPlant()
    for p in (a, b):
        p.set_torques(-3.0, 3.0)
        p.step(200)
    assert np.array_equal(a.data.qvel, b.data.qvel)
    b.set_friction(0.1)
    a.step()
    b.step()
    wa, wb = a.measure().wheel_speed, b.measure().wheel_speed
    # lower mu: the same torque spins every wheel faster, in its own direction
    assert np.all(np.abs(wb) > np.abs(wa))
    np.testing.assert_array_equal(b.friction(), 0.1)
    np.testing.assert_array_equal(b.measure().mu, 0.1)


def test_same_inputs_bit_identical() -> None:
    rng = np.random.default_rng(3)
    torques = rng.uniform(-4.0, 4.0, (20, 4))
    runs = []
    for _ in range(2):
        p = MujocoPlant()
        p.reset([0.2, 1.0, -1.0], [0.3, 0.2, 0.0])
        for tau in torques:
            p.set_wheel_torques(tau)
            p.step(25)
        runs.append((p.data.qpos.copy(), p.data.qvel.copy(), p.measure()))
    assert np.array_equal(runs[0][0], runs[1][0])
    assert np.array_equal(runs[0][1], runs[1][1])
    m0, m1 = runs[0][2], runs[1][2]
    for f in ("q", "eta", "wheel_speed", "slip", "v_yi", "normal_force"):
        assert np.array_equal(getattr(m0, f), getattr(m1, f)), f


def test_reset_places_pose_and_velocity(plant: MujocoPlant, geometry) -> None:
    q, eta = np.array([7.0, 1.5, -2.0]), np.array([0.8, 0.4, -0.05])
    plant.reset(q, eta)
    me = plant.measure()
    assert plant.time == 0.0
    np.testing.assert_allclose(me.q, q, atol=1e-12)  # theta is not wrapped
    np.testing.assert_allclose(me.eta, eta, atol=1e-12)
    c, r = geometry.c, geometry.r
    expected = np.array([eta[1] - c * eta[0]] * 2 + [eta[1] + c * eta[0]] * 2) / r
    np.testing.assert_allclose(me.wheel_speed, expected, atol=1e-12)
    np.testing.assert_allclose(me.slip, 0.0, atol=1e-12)  # wheels roll with the body
    assert me.p_ix == pytest.approx(-eta[2] / eta[0])
    np.testing.assert_allclose(me.v_yi, eta[2] + eta[0] * geometry.wheel_x, atol=1e-12)


def test_torque_split_and_contact_xy(plant: MujocoPlant, geometry) -> None:
    plant.set_torques(-3.0, 5.0)
    np.testing.assert_array_equal(plant.data.ctrl[plant.ids.ctrl], [-1.5, -1.5, 2.5, 2.5])
    plant.reset([math.pi / 2, 1.0, 2.0])
    xy = plant.wheel_contact_xy()
    # heading +Y: body x -> world +Y, body y -> world -X
    expected = np.column_stack([1.0 - geometry.wheel_y, 2.0 + geometry.wheel_x])
    np.testing.assert_allclose(xy, expected, atol=1e-9)
    names, pos, quat = plant.body_poses()
    assert names[0] == "chassis" and len(names) == pos.shape[0] == quat.shape[0] == 5
    np.testing.assert_allclose(np.linalg.norm(quat, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(pos[1:, :2], xy, atol=1e-12)


# ---------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((math.nan, 0.0), "finite"),
        ((0.0, math.inf), "finite"),
        ((8.5, 0.0), "tau_L"),
        ((0.0, -8.5), "tau_R"),
    ],
)
def test_bad_side_torques(plant: MujocoPlant, args, match: str) -> None:
    with pytest.raises(InputError, match=match):
        plant.set_torques(*args)
    assert np.all(plant.data.ctrl == 0.0)  # nothing applied, nothing clamped


@pytest.mark.parametrize(
    ("tau", "match"),
    [
        ([0, 0, math.nan, 0], "finite"),
        ([0, 4.01, 0, 0], "wheel torque 2"),
        ([1, 2, 3], "shape"),
        ("abc", "numbers"),
    ],
)
def test_bad_wheel_torques(plant: MujocoPlant, tau, match: str) -> None:
    with pytest.raises(InputError, match=match):
        plant.set_wheel_torques(tau)
    assert np.all(plant.data.ctrl == 0.0)


@pytest.mark.parametrize(
    ("mu", "match"),
    [(0.0, "> 0"), ([0.7, 0.7, -0.1, 0.7], "> 0"), (math.nan, "finite"), ([0.5, 0.5], "shape")],
)
def test_bad_friction(plant: MujocoPlant, mu, match: str) -> None:
    before = plant.friction()
    with pytest.raises(InputError, match=match):
        plant.set_friction(mu)
    np.testing.assert_array_equal(plant.friction(), before)


def test_bad_reset_and_step(plant: MujocoPlant) -> None:
    with pytest.raises(InputError, match="q must be finite"):
        plant.reset([0.0, math.nan, 0.0])
    with pytest.raises(InputError, match="eta"):
        plant.reset([0.0, 0.0, 0.0], [1.0, 2.0])
    for n in (0, -1, 1.5, True):
        with pytest.raises(InputError, match="positive integer"):
            plant.step(n)
    with pytest.raises(InputError, match=r"\(tau_L, tau_R\) must be 1 rows of 2 numbers"):
        plant.batch_plant.set_side_torques([[1.0, 2.0], [3.0]], np.ones(1, dtype=bool))


def test_mujoco_warning_is_simulation_error(plant: MujocoPlant) -> None:
    plant.data.qvel[plant.ids.root_dof] = math.nan  # MuJoCo detects and warns (bad qvel)
    with pytest.raises(SimulationError, match="MuJoCo warning"):
        plant.step()


def test_body_velocity_is_mujocos_com_velocity_in_the_heading_frame(plant: MujocoPlant) -> None:
    """eta, refreshed by every step, is MuJoCo's own velocity of the robot's COM (the chassis
    origin): cvel, the world yaw rate and the world linear velocity at the subtree COM, turned into
    the heading frame."""
    plant.reset(np.array([0.7, 0.2, -0.1]), np.array([0.3, 0.2, 0.0]))
    chassis = plant.ids.chassis
    moved = 0.0
    for k in range(400):
        plant.set_torques(-2.5 + 0.01 * k, 3.0)
        plant.step()
        eta = plant.body_velocity()
        assert all(type(v) is float for v in eta)
        np.testing.assert_array_equal(eta, plant.measure().eta)
        d = plant.mjdata()
        np.testing.assert_allclose(d.subtree_com[chassis], d.xpos[chassis], atol=1e-15)
        ang, lin = d.cvel[chassis, :3], d.cvel[chassis, 3:]  # world frame, at the subtree COM
        th = plant.measure().q[0]
        c, s_ = math.cos(th), math.sin(th)
        assert eta[0] == pytest.approx(ang[2], abs=1e-12)
        assert eta[1] == pytest.approx(c * lin[0] + s_ * lin[1], abs=1e-12)
        assert eta[2] == pytest.approx(-s_ * lin[0] + c * lin[1], abs=1e-12)
        moved = max(moved, abs(eta[0]), abs(eta[2]))
    assert moved > 0.1  # it turned


def test_side_torques_of_other_number_types_take_the_checked_path(plant: MujocoPlant) -> None:
    plant.set_torques(np.float64(1.5), 2)  # numpy scalar and int: converted, then applied
    assert plant.data.ctrl[plant.ids.ctrl].tolist() == [0.75, 0.75, 1.0, 1.0]
    with pytest.raises(InputError, match=r"must be finite, got \[nan, 1.0\]"):
        plant.set_torques(np.float64("nan"), 1.0)
    with pytest.raises(InputError, match=r"must be finite, got \[1.0, nan\]"):
        plant.set_torques(1.0, math.nan)


# ---------------------------------------------------------------- N robots: MujocoBatchPlant
def test_yaw_increment_is_wrap_angle_exactly() -> None:
    """The unwrapping increment equals controllers.se2.wrap_angle bit for bit (the one wrap)."""
    rng = np.random.default_rng(2)
    a = rng.uniform(-math.pi, math.pi, (20000, 2))
    edges = [math.pi, -math.pi, 0.0, -0.0, math.nextafter(math.pi, 0), math.nextafter(-math.pi, 0)]
    pairs = [*map(tuple, a.tolist()), *((x, y) for x in edges for y in edges)]
    for yaw, prev in pairs:
        assert yaw_increment(yaw, prev) == wrap_angle(yaw - prev), (yaw, prev)


def _robots(n: int = 5):
    """n robots' poses, velocities, frictions and side-torque schedules, all different."""
    rng = np.random.default_rng(17)
    q = np.column_stack([rng.uniform(-3, 3, n), rng.uniform(-2, 2, n), rng.uniform(-2, 2, n)])
    eta = np.column_stack([rng.uniform(-0.5, 0.5, n), rng.uniform(-0.3, 0.3, n), np.zeros(n)])
    mu = rng.uniform(0.4, 1.0, (n, 4))
    tau = rng.uniform(-6.0, 6.0, (8, n, 2))  # a new pair every 100 steps
    tau[:, 0] = [-3.0, 5.0]  # robot 0 turns hard
    return q, eta, mu, tau


def _drive(plant, robots, order, steps: int = 800):
    """Run ``plant`` with robots[order]; per step the state rows, q, eta, wheel speeds, normals."""
    q, eta, mu, tau = robots
    plant.reset(q[order], eta[order])
    plant.set_friction(mu[order])
    every = np.ones(plant.n, dtype=bool)
    state = plant.batch.state
    out = []
    for k in range(steps):
        plant.set_side_torques(tau[k // 100][order], every)
        plant.step(every)
        out.append(
            (state.copy(), plant.q.copy(), plant.eta.copy(), plant.wheel_speed.copy(),
             plant.normal_forces())
        )  # fmt: skip
    return out


def test_batch_steps_bit_identical_to_mj_step_on_one_mjdata() -> None:
    """Robot 0 of a batch against mujoco.mj_step on one MjData: qpos, qvel, xpos every step of a
    turning run with a friction change, from a pose with velocity."""
    plant = MujocoBatchPlant(n=2, nthread=1)
    m, ids = plant.model, plant.ids
    d = mujoco.MjData(m)
    q0, eta0 = np.array([[0.4, 0.3, -0.2], [0, 0, 0]]), np.array([[0.3, 0.2, 0.0], [0, 0, 0]])
    plant.reset(q0, eta0)
    # the same placement by hand on the MjData (the former MujocoPlant.reset)
    mujoco.mj_resetDataKeyframe(m, d, ids.home_key)
    qa, va, (th, x, y), (om, vx, vy) = ids.root_qpos, ids.root_dof, q0[0], eta0[0]
    d.qpos[qa : qa + 2] = x, y
    d.qpos[qa + 3 : qa + 7] = (math.cos(th / 2), 0.0, 0.0, math.sin(th / 2))
    ct, st = math.cos(th), math.sin(th)
    d.qvel[va : va + 3] = (ct * vx - st * vy, st * vx + ct * vy, 0.0)
    d.qvel[va + 3 : va + 6] = (0.0, 0.0, om)
    g = plant.geometry
    w_l, w_r = (vx - g.c * om) / g.r, (vx + g.c * om) / g.r
    d.qvel[ids.wheel_dofs] = (w_l, w_l, w_r, w_r)
    mujoco.mj_forward(m, d)
    qpos, qvel, xpos = plant.batch.bind("qpos"), plant.batch.bind("qvel"), plant.batch.bind("xpos")
    assert qpos[0].tobytes() == d.qpos.tobytes() and qvel[0].tobytes() == d.qvel.tobytes()
    rng = np.random.default_rng(5)
    tau = np.zeros((2, 2))
    every = np.ones(2, dtype=bool)
    yaw_turned = 0.0
    for k in range(1500):
        if k % 150 == 0:
            tau[0] = rng.uniform(-7.0, 7.0, 2)
            d.ctrl[ids.ctrl] = np.repeat(0.5 * tau[0], 2)
        if k == 700:
            plant.set_friction([[0.45, 0.8, 0.6, 0.5], [0.7] * 4])
            m.geom_friction[ids.wheel_geoms, 0] = (0.45, 0.8, 0.6, 0.5)
        plant.set_side_torques(tau, every)
        plant.step(every)
        mujoco.mj_step(m, d)
        mujoco.mj_kinematics(m, d)  # the batch's positions are current after a step
        assert qpos[0].tobytes() == d.qpos.tobytes(), k
        assert qvel[0].tobytes() == d.qvel.tobytes(), k
        assert xpos[0].tobytes() == d.xpos.tobytes(), k
        yaw_turned = max(yaw_turned, abs(plant.q[0, 0] - q0[0, 0]))
    assert yaw_turned > 0.3 and not plant.failed.any()  # it really turned


def test_batch_robot_is_the_same_alone_anywhere_in_the_batch_and_any_nthread() -> None:
    robots = _robots(5)
    runs = {
        "batch nthread 1": (MujocoBatchPlant(n=5, nthread=1), [0, 1, 2, 3, 4]),
        "batch nthread 2": (MujocoBatchPlant(n=5, nthread=2), [0, 1, 2, 3, 4]),
        "permuted": (MujocoBatchPlant(n=5, nthread=2), [3, 2, 4, 0, 1]),
    }
    result = {name: (_drive(p, robots, order), order) for name, (p, order) in runs.items()}
    for i in range(5):
        alone = _drive(MujocoBatchPlant(n=1, nthread=1), robots, [i])
        for name, (res, order) in result.items():
            j = order.index(i)
            for k, (a, b) in enumerate(zip(alone, res, strict=True)):
                for x, y in zip(a, b, strict=True):
                    assert x[0].tobytes() == y[j].tobytes(), (name, i, k)
    # and the robots did differ from each other
    last = result["batch nthread 1"][0][-1][1]
    assert len({row.tobytes() for row in last}) == 5


def test_failed_robot_stops_alone_with_its_reason() -> None:
    robots = _robots(5)
    ref = _drive(MujocoBatchPlant(n=5, nthread=2), robots, [0, 1, 2, 3, 4], 600)
    plant = MujocoBatchPlant(n=5, nthread=2)
    q, eta, mu, tau = robots
    plant.reset(q, eta)
    plant.set_friction(mu)
    every = np.ones(5, dtype=bool)
    qvel = plant.batch.bind("qvel")
    for k in range(600):
        if k == 300:  # robot 2's state goes bad: MuJoCo warns (and resets its data)
            qvel[2, plant.ids.root_dof] = math.nan
            before = plant.q[2].copy(), plant.eta[2].copy()
        plant.set_side_torques(tau[k // 100], every)
        plant.step(every)
        for i in (0, 1, 3, 4):
            assert plant.q[i].tobytes() == ref[k][1][i].tobytes(), (i, k)
            assert plant.batch.state[i].tobytes() == ref[k][0][i].tobytes(), (i, k)
    assert plant.failed.tolist() == [False, False, True, False, False] and plant.n_failed == 1
    assert plant.reasons[2] == "MuJoCo warning at t = 0.3010 s: mjWARN_BADQVEL"
    assert [plant.reasons[i] for i in (0, 1, 3, 4)] == [None] * 4
    assert plant.status[2] == 1 << int(mujoco.mjtWarning.mjWARN_BADQVEL)
    assert plant.describe(int(plant.status[2]), 2) == plant.reasons[2]
    # it kept the pose and velocity it had before the failing step, and is not stepped again
    assert (
        plant.q[2].tobytes() == before[0].tobytes()
        and plant.eta[2].tobytes() == before[1].tobytes()
    )
    frozen = plant.batch.state[2].copy()
    plant.step(every)
    assert plant.batch.state[2].tobytes() == frozen.tobytes()
    out = measurement_buffers(5, 1, len(plant.body_names))
    plant.measure(out, 0, every)  # MuJoCo reset its data: a failed robot is not measured
    np.testing.assert_array_equal(out["q"][2], 0.0)
    np.testing.assert_array_equal(out["q"][[0, 1, 3, 4], 0], plant.q[[0, 1, 3, 4]])
    plant.reset(q, eta)  # a reset brings it back
    assert not plant.failed.any() and plant.n_failed == 0 and plant.reasons == [None] * 5


def _arena_use(model: mujoco.MjModel, sunk: bool) -> tuple[int, int]:
    """(most arena bytes used, most contacts) of one robot over the steps of the test below: 100
    steps driving, then (``sunk``: with its chassis box in the floor) 200 more, on this MuJoCo."""
    ids = RobotIds.resolve(model)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, ids.home_key)
    data.ctrl[ids.ctrl] = (0.5, 0.5, 1.0, 1.0)  # (tau_L, tau_R) = (1, 2) N m, split per side
    ncon = 0
    for k in range(300):
        if sunk and k == 100:
            data.qpos[ids.root_qpos + 2] = 0.03
        mujoco.mj_step(model, data)
        ncon = max(ncon, int(data.ncon))
    return int(data.maxuse_arena), ncon


def test_mujoco_error_in_one_robot_stops_it_alone() -> None:
    """A robot for which MuJoCo raises (here: its constraint solver overflows a small arena, as a
    robot sunk into the floor has twice the contacts) is failed with MuJoCo's message on one line;
    the others step on, bit-identical to a batch without it.

    The arena is sized on the installed MuJoCo (the bytes a solve needs change between releases:
    4.0.1 needs about 12 kB for four contacts and 20 kB for eight, 4.1.0 and 4.2.0 about 9 and
    14 kB): halfway between what a driving robot and a sunk one use.
    """
    full = load_model()
    (use4, ncon4), (use8, ncon8) = _arena_use(full, sunk=False), _arena_use(full, sunk=True)
    assert (ncon4, ncon8) == (4, 8) and use8 > 1.2 * use4, (use4, use8)
    spec = mujoco.MjSpec.from_file(str(default_scene()))
    spec.memory = (use4 + use8) // 2 // 8 * 8  # enough for four wheel contacts, not for eight
    model = spec.compile()
    assert model.narena == spec.memory
    plant, ref = MujocoBatchPlant(model, n=3, nthread=2), MujocoBatchPlant(model, n=3, nthread=2)
    every = np.ones(3, dtype=bool)
    tau = np.array([[1.0, 2.0], [1.0, 2.0], [-2.0, 3.0]])
    for p in (plant, ref):
        p.set_side_torques(tau, every)
        for _ in range(100):
            p.step(every)
    plant.batch.bind("qpos")[1, plant.ids.root_qpos + 2] = 0.03  # the chassis box in the floor
    q1 = plant.q[1].copy()
    for _ in range(200):
        plant.step(every)
        ref.step(every)
        for i in (0, 2):
            assert plant.batch.state[i].tobytes() == ref.batch.state[i].tobytes()
            assert plant.eta[i].tobytes() == ref.eta[i].tobytes()
    assert plant.failed.tolist() == [False, True, False] and not ref.failed.any()
    reason = plant.reasons[1]
    assert reason.startswith("MuJoCo error at t = 0.1010 s: mj_stackAlloc: out of memory")
    assert f"narena = {model.narena} " in reason  # MuJoCo's own message, about this arena
    assert "\n" not in reason
    assert plant.q[1].tobytes() == q1.tobytes()  # its state before the failing step is kept


def test_inactive_robots_are_not_stepped_torqued_or_measured() -> None:
    plant = MujocoBatchPlant(n=3, nthread=1)
    plant.reset(np.zeros((3, 3)), [[0.5, 0.2, 0.0]] * 3)
    active = np.array([True, False, True])
    state1 = plant.batch.state[1].copy()
    out = measurement_buffers(3, 2, len(plant.body_names))
    for _ in range(50):
        plant.set_side_torques(np.full((3, 2), 2.0), active)
        plant.step(active)
    plant.measure(out, 1, active)
    assert plant.batch.state[1].tobytes() == state1.tobytes()
    np.testing.assert_array_equal(out["q"][1], 0.0)
    np.testing.assert_array_equal(out["q"][[0, 2], 1], plant.q[[0, 2]])
    np.testing.assert_array_equal(out["q"][:, 0], 0.0)
    assert plant.q[0, 1] > 0.01  # the active ones drove
    every = np.ones(3, dtype=bool)
    plant.step(every)  # the inactive one steps again once active
    assert plant.batch.state[1].tobytes() != state1.tobytes()


def test_per_robot_friction_acts_low_mu_skids_more() -> None:
    """Robots with the same pose and torques (a skid turn), different wheel friction: the low-mu
    robot's wheels slip and skid sideways more (it spins instead of driving round); equal mu gives
    equal bits."""
    plant = MujocoBatchPlant(n=3, nthread=2)
    plant.reset(np.zeros((3, 3)))
    plant.set_friction([[0.3] * 4, [1.0] * 4, [1.0] * 4])
    every = np.ones(3, dtype=bool)
    out = measurement_buffers(3, 1500, len(plant.body_names))
    tau = np.array([[-2.0, 5.0]] * 3)
    for k in range(1500):
        plant.set_side_torques(tau, every)
        plant.step(every)
        plant.measure(out, k, every)
    slip = np.mean(np.abs(out["wheel_slip"][:, 500:]), axis=(1, 2))  # longitudinal [m/s]
    skid = np.mean(np.abs(out["wheel_vy"][:, 500:]), axis=(1, 2))  # lateral, at the contacts
    assert slip[0] > 2.0 * slip[1] and skid[0] > 2.0 * skid[1], (slip, skid)
    np.testing.assert_array_equal(out["mu"][0], 0.3)
    np.testing.assert_array_equal(out["mu"][1:], 1.0)
    assert out["q"][1].tobytes() == out["q"][2].tobytes()


def test_normal_forces_carry_each_robots_weight_at_rest() -> None:
    plant = MujocoBatchPlant(n=4, nthread=2)
    q = np.array([[0.0, 0.0, 0.0], [1.2, 3.0, -1.0], [-2.5, -4.0, 2.0], [3.0, 0.5, 0.5]])
    plant.reset(q)
    plant.set_friction([[0.7] * 4, [0.4] * 4, [1.0] * 4, [0.5, 0.6, 0.7, 0.8]])
    every = np.ones(4, dtype=bool)
    g = plant.geometry
    for _ in range(1000):
        plant.step(every)
    out = measurement_buffers(4, 1, len(plant.body_names))
    plant.measure(out, 0, every)
    normal = out["wheel_normal"][:, 0]
    np.testing.assert_allclose(normal.sum(axis=1), g.m * g.g, rtol=1e-6)
    np.testing.assert_allclose(normal, np.broadcast_to(g.static_loads, (4, 4)), rtol=0.01)
    np.testing.assert_allclose(plant.q, q, atol=1e-6)  # and nobody crept
    # the wheel contacts are the wheel centres below the rigid layout
    for i in range(4):
        assert out["wheel_xy"][i, 0] == pytest.approx(wheel_points(plant.q[i], g), abs=1e-6)
    np.testing.assert_array_equal(out["wheel_xy"][:, 0], plant.wheel_contact_xy())
    np.testing.assert_allclose(np.linalg.norm(out["body_quat"][:, 0], axis=-1), 1.0, atol=1e-12)


def test_batch_bad_input_names_the_robot_and_applies_nothing() -> None:
    plant = MujocoBatchPlant(n=3, nthread=1)
    every = np.ones(3, dtype=bool)
    ctrl = plant.batch.bind("ctrl")
    with pytest.raises(InputError, match=r"^robot 1: tau_R = -8.5 N m is beyond the side limit"):
        plant.set_side_torques(np.array([[1.0, 1.0], [0.0, -8.5], [1.0, 1.0]]), every)
    with pytest.raises(InputError, match=r"^robot 2: \(tau_L, tau_R\) must be finite"):
        plant.set_side_torques(np.array([[1.0, 1.0], [1.0, 1.0], [np.nan, 1.0]]), every)
    np.testing.assert_array_equal(ctrl, 0.0)
    plant.set_side_torques(
        np.array([[1.0, 1.0], [0.0, -8.5], [1.0, 1.0]]), ~np.eye(3, dtype=bool)[1]
    )
    np.testing.assert_array_equal(ctrl[1], 0.0)  # the inactive robot's torques are not checked
    np.testing.assert_array_equal(ctrl[[0, 2]][:, plant.ids.ctrl], 0.5)
    with pytest.raises(InputError, match=r"shape \(3, 2\)"):
        plant.set_side_torques(np.zeros((2, 2)), every)
    with pytest.raises(InputError, match=r"active must be an \(3,\) bool array"):
        plant.step(np.ones(2, dtype=bool))
    with pytest.raises(InputError, match=r"mu\[0\] \(wheel 1\) of robot 2 must be finite and > 0"):
        plant.set_friction([[0.7] * 4, [0.7] * 4, [-1.0, 0.7, 0.7, 0.7]])
    with pytest.raises(InputError, match=r"q must have shape \(3, 3\)"):
        plant.reset(np.zeros(3))
    with pytest.raises(InputError, match=r"out has no array 'body_pos'"):
        plant.measure(measurement_buffers(3, 1), 0, every)
    assert isinstance(plant, BatchPlant)


def test_the_raw_batch_step_is_mujocos_step_without_its_wrapper() -> None:
    """The plant steps through MuJoCo's private compiled ``Batch._b.step`` (``raw_batch_step``);
    if MuJoCo renames or changes it, this fails here first: same bits as the public ``step``."""
    from ssmr_mj.plant.layout import raw_batch_step

    model = load_model()
    ids = RobotIds.resolve(model)
    a, b = (mujoco.batch.Batch(model, 2, nthread=1, persistent=True) for _ in range(2))
    for x in (a, b):
        x.reset(keyframe=ids.home_key)
        x.bind("ctrl")[:, ids.ctrl] = (1.0, 1.0, 2.0, 2.0)
    raw = raw_batch_step(a)
    for _ in range(300):
        assert raw(None, 1, int(mujoco.mjtStage.mjSTAGE_VEL)) == 0
        b.step(None, 1, mujoco.mjtStage.mjSTAGE_VEL)
    assert a.state.tobytes() == b.state.tobytes()
    assert raw(np.array([1], dtype=np.int32), 1, 0) == 0  # one simulation only
    assert a.state[0].tobytes() == b.state[0].tobytes()
    assert a.state[1].tobytes() != b.state[1].tobytes()


def test_bound_side_torques_fail_a_robot_alone() -> None:
    """The loop's per-step torque input: a robot given a non-finite or too large torque fails
    alone with its reason, its motors unchanged; the others are driven as ``set_side_torques``
    would."""
    plant, ref = MujocoBatchPlant(n=3, nthread=1), MujocoBatchPlant(n=3, nthread=1)
    tau = np.array([[1.0, 2.0], [1.0, 2.0], [-2.0, 3.0]])
    every = np.ones(3, dtype=bool)
    drive = plant.bind_side_torques(tau, every)
    drive()
    ref.set_side_torques(tau, every)
    assert plant.batch.state.tobytes() == ref.batch.state.tobytes()
    ctrl1 = plant.batch.bind("ctrl")[1].copy()
    tau[1] = (np.nan, 0.0)
    drive()
    assert plant.failed.tolist() == [False, True, False]
    assert plant.reasons[1].startswith("side torques not finite or beyond +-8.0 N m at t = ")
    np.testing.assert_array_equal(plant.batch.bind("ctrl")[1], ctrl1)
    tau[0] = (9.0, 0.0)  # beyond the side limit 2 tau_max = 8 N m: refused, not clamped
    drive()
    assert plant.failed.tolist() == [True, True, False]
    assert plant.n_failed == 2
