"""The limits of a run: one typed path from the model and the scenario (ssmr_mj.limits), and the
limits that follow friction at every control tick.

- resolve_limits fills every default from the model, the same numbers the scenario section's own
  resolution gives, and picks the mode by plant: estimate on the MuJoCo plant with a table, fixed
  on the paper's plants or with a given a_max;
- a mode that cannot run is refused with one line saying why and what to use;
- the per-tick limits: a_max = safety x the table's conservative boundary at mu (the same bits as
  IcrBoundary.a_max), v_max and the rates x min(1, mu / 0.4), the table's lowest value below its
  lowest mu (counted), fixed robots untouched, the oracle at the lowest true mu_i, and on the
  paper's plants the friction bound (13) at the true mu_i.
"""

from __future__ import annotations

import dataclasses
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from ssmr_mj.batch import ResolvedScene, build
from ssmr_mj.controllers.scaling import LIMITS, a_max_from_friction
from ssmr_mj.errors import InputError, ScenarioError
from ssmr_mj.icr_boundary import PAPER_MU_LOW, icr_boundary_path, load_icr_boundary
from ssmr_mj.limits import A_MAX_MODES, MU_REF, FrictionLimit, resolve_limits
from ssmr_mj.model import load_model, read_geometry
from ssmr_mj.paths import default_scene, icr_boundary_dir, models_dir
from ssmr_mj.scenario import LimitsSection, PlantSection, load_scenario

SCENE = default_scene()
TABLE = load_icr_boundary(icr_boundary_path(SCENE))
V, A = LIMITS.index("v_max"), LIMITS.index("a_max")


def _resolve(section: LimitsSection, plant: str = "mujoco", scene: Path = SCENE, mu=0.5):
    rs = ResolvedScene.read(scene, plant)
    return resolve_limits(
        section, plant_kind=plant, scene=scene, geometry=rs.geometry,
        mu_bounds=(np.full(4, mu), np.full(4, 1.0)), boundary=rs.boundary, gyro=rs.gyro,
    )  # fmt: skip


@pytest.mark.parametrize(
    "section",
    [
        LimitsSection(),
        LimitsSection(motor_headroom=0.0, safety=0.5),
        LimitsSection(v_max=0.3, omega_max=1.0, wheel_speed_max=9.0, a_max=2.0),
        LimitsSection(accel_max=1.0, alpha_max=4.0, a_max_from="fixed"),
    ],
)
def test_the_velocity_limits_are_the_models_and_the_sections(section, geometry):
    for plant in ("mujoco", "ideal"):
        got = _resolve(section, plant, mu=0.4)
        v = got.velocity
        # a DC motor keeps motor_headroom of its stall torque at the default wheel-speed limit:
        # tau_max (1 - w / w0) = headroom tau_max at w = (1 - headroom) w0
        w = section.wheel_speed_max or (1.0 - section.motor_headroom) * geometry.wheel_speed_max
        assert v.wheel_speed_max == w
        assert v.v_max == (section.v_max or geometry.r * w)
        # turning in place without slip: v_x = 0, wheel speed c omega / r at the limit
        assert v.omega_max == (section.omega_max or geometry.r * w / geometry.c)
        assert (v.c, v.r) == (geometry.c, geometry.r)
        if got.a_max_from == "fixed" and plant == "ideal":
            # the corrected (13) on the paper's plant: |v_x omega| <= sum(mu_i N_i) / m with the
            # static loads; for a uniform mu that is mu g (not 2 mu g as printed)
            want = section.a_max or section.safety * 0.4 * geometry.g
            assert math.isclose(v.a_max, want, rel_tol=1e-12) and v.a_max == got.a_max
        elif section.a_max is not None:
            assert v.a_max == section.a_max == got.a_max
    off = _resolve(dataclasses.replace(section, scaling=False))
    assert off.velocity is None and off.rates is None and off.a_max > 0


def test_the_mode_by_plant_and_the_ceiling(tmp_path):
    est = _resolve(LimitsSection())
    assert est.a_max_from == "estimate" and est.boundary is not None
    # the ceiling a_max(t) never exceeds: the table's highest boundary (here the fixed value too)
    assert est.a_max == 0.8 * float(TABLE.limit[-1])
    fixed = _resolve(LimitsSection(a_max_from="fixed"))
    assert fixed.a_max == 0.8 * TABLE.a_max(PAPER_MU_LOW)  # today's default, the same bits
    assert _resolve(LimitsSection(a_max=0.5)).a_max_from == "fixed"
    for plant in ("ideal", "unicycle"):
        assert _resolve(LimitsSection(), plant).a_max_from == "fixed"
        assert _resolve(LimitsSection(a_max_from="oracle"), plant).a_max_from == "oracle"
    # a robot copied without its table: nothing to follow, so fixed (the friction bound (13))
    alone = tmp_path / "alone"
    alone.mkdir()
    shutil.copy(models_dir() / "mms" / "mms.xml", alone / "mms.xml")
    shutil.copy(models_dir() / "mms" / "scene.xml", alone / "scene.xml")
    bare = _resolve(LimitsSection(), scene=alone / "scene.xml", mu=0.4)
    assert bare.a_max_from == "fixed" and bare.boundary is None
    with pytest.raises(InputError, match=r"needs the robot's ICR boundary table .* use 'fixed'"):
        _resolve(LimitsSection(a_max_from="oracle"), scene=alone / "scene.xml")


def test_a_mode_that_cannot_run_is_refused_with_the_modes(tmp_path):
    with pytest.raises(InputError, match=r"the ideal plant takes velocities .* use 'fixed' or"):
        _resolve(LimitsSection(a_max_from="estimate"), "ideal")
    with pytest.raises(
        InputError, match=r"a_max_from: must be one of 'estimate', 'oracle', 'fixed', got 'guess'"
    ):
        LimitsSection(a_max_from="guess")  # type: ignore[arg-type]
    with pytest.raises(InputError, match=r"a_max_from: 'estimate' makes a_max follow friction"):
        LimitsSection(a_max=0.5, a_max_from="estimate")
    p = tmp_path / "x.toml"
    p.write_text('name = "x"\n[limits]\na_max_from = "estimat"\n')
    with pytest.raises(ScenarioError) as info:
        load_scenario(p)
    msg = str(info.value)
    assert "limits.a_max_from: must be one of 'estimate', 'oracle', 'fixed'" in msg
    assert "did you mean 'estimate'" in msg and "\n" not in msg
    sc = dataclasses.replace(load_scenario("figure-eight"), plant=PlantSection(kind="ideal"))
    sc = dataclasses.replace(sc, limits=dataclasses.replace(sc.limits, a_max_from="estimate"))
    with pytest.raises(InputError, match="has no torques to estimate friction from"):
        build(sc)
    assert A_MAX_MODES == ("estimate", "oracle", "fixed")


def _friction_limit(modes: list[str], plant: str = "mujoco") -> tuple[FrictionLimit, np.ndarray]:
    base = load_scenario("figure-eight")
    robots = []
    for m in modes:
        sec = dataclasses.replace(base.limits, a_max_from=m, safety=0.7)
        robots.append(_resolve(sec, plant, mu=0.4))
    model = load_model(SCENE)
    geo = read_geometry(model)
    fl = FrictionLimit(robots, geo, model if plant == "mujoco" else None, 0.7)
    rows = [[getattr(r.velocity, f) for f in LIMITS] for r in robots]
    return fl, np.array(rows)


def test_the_limits_follow_the_table_at_every_tick():
    mus = np.concatenate([TABLE.mu, TABLE.mu - 1e-9, TABLE.mu + 1e-9, [0.05, 0.099, 0.33, 2.0]])
    n = len(mus)
    fl, rows = _friction_limit(["estimate"] * n)
    fl.estimator._rows["mu_hat"] = mus  # the estimates, as if they had converged there
    limits = rows.copy()
    rates0 = np.tile([4.0, 1.0], (n, 1))
    rates = rates0.copy()
    act = np.ones(n, dtype=bool)
    bad = fl.tick(None, act, limits, rates, 0.01)
    assert bad.size == 0
    # the same bits as the table's own a_max(mu), safety 0.7, the lowest value below 0.1
    want = np.array([0.7 * TABLE.a_max(max(m, float(TABLE.mu[0]))) for m in fl.mu_hat])
    np.testing.assert_array_equal(limits[:, A], want)
    f = np.minimum(1.0, fl.mu_hat / MU_REF)
    np.testing.assert_array_equal(limits[:, V], rows[:, V] * f)
    np.testing.assert_array_equal(rates, rates0 * f[:, None])
    others = [i for i in range(len(LIMITS)) if i not in (A, V)]
    np.testing.assert_array_equal(limits[:, others], rows[:, others])
    assert fl.clamped.tolist() == [int(m < TABLE.mu[0]) for m in fl.mu_hat]
    assert fl.clamped.sum() == 3  # 0.1 - 1e-9, 0.05 and 0.099; 0.1 itself is not clamped
    np.testing.assert_array_equal(fl.mu_used, fl.mu_hat)


def test_a_higher_step_of_the_table_is_climbed_gradually():
    fl, rows = _friction_limit(["oracle"])
    limits, rates = rows.copy(), np.tile([4.0, 1.0], (1, 1))
    act = np.ones(1, dtype=bool)
    slope = np.max(np.diff(TABLE.limit) / np.diff(TABLE.mu))
    rise = 0.7 * slope * 0.1  # safety x the steepest slope x rise_rate [m/s^2 per s]
    fl.tick(np.full((1, 4), 0.2), act, limits, rates, 0.01)
    low = limits[0, A]
    assert low == 0.7 * TABLE.a_max(0.2)
    seen = []
    for _ in range(200):  # the friction jumps to 0.5: the limit climbs at `rise`
        fl.tick(np.full((1, 4), 0.5), act, limits, rates, 0.01)
        seen.append(limits[0, A])
    top = 0.7 * TABLE.a_max(0.5)
    np.testing.assert_allclose(np.diff(seen)[: int((top - low) / (rise * 0.01)) - 1], rise * 0.01)
    assert seen[-1] == top
    fl.tick(np.full((1, 4), 0.2), act, limits, rates, 0.01)  # and falls at once
    assert limits[0, A] == low


def test_fixed_robots_are_untouched_and_the_oracle_takes_the_lowest_true_mu():
    fl, rows = _friction_limit(["fixed", "oracle", "estimate"])
    limits, rates = rows.copy(), np.tile([4.0, 1.0], (3, 1))
    mu_true = np.array([[0.1, 0.2, 0.3, 0.4], [0.9, 0.25, 0.7, 0.31], [1.0, 1.0, 1.0, 1.0]])
    fl.tick(mu_true, np.ones(3, dtype=bool), limits, rates, 0.01)
    np.testing.assert_array_equal(limits[0], rows[0])
    np.testing.assert_array_equal(rates[0], [4.0, 1.0])
    assert np.isnan(fl.mu_used[0]) and fl.mu_used[1] == 0.25
    assert limits[1, A] == 0.7 * TABLE.a_max(0.25)
    assert limits[2, A] == 0.7 * TABLE.a_max(0.25)  # the estimate starts at mu_start = 0.25
    # inactive robots are not touched either
    before = limits.copy()
    fl.tick(mu_true * 0.5, np.array([False, False, False]), limits, rates, 0.01)
    np.testing.assert_array_equal(limits, before)


def test_the_oracle_on_a_paper_plant_is_the_friction_bound_at_the_true_mu(geometry):
    fl, rows = _friction_limit(["oracle", "fixed"], plant="ideal")
    assert fl.estimator is None and np.all(np.isnan(fl.mu_hat))
    limits, rates = rows.copy(), np.tile([4.0, 1.0], (2, 1))
    mu_true = np.array([[0.4, 0.5, 0.9, 1.0], [0.4, 0.5, 0.9, 1.0]])
    fl.tick(mu_true, np.ones(2, dtype=bool), limits, rates, 0.01)
    want = a_max_from_friction(mu_true[0].tolist(), geometry.g, geometry.a, geometry.b, 0.7)
    assert limits[0, A] == pytest.approx(want, rel=1e-15)
    np.testing.assert_array_equal(limits[1], rows[1])
    np.testing.assert_array_equal(rates, np.tile([4.0, 1.0], (2, 1)))  # (13) alone moves


def test_a_non_finite_estimate_is_named_and_its_limits_kept():
    fl, rows = _friction_limit(["estimate", "estimate"])
    limits, rates = rows.copy(), np.tile([4.0, 1.0], (2, 1))
    fl.estimator._rows["bad"][1] = 1.0  # robot 1 measured something not finite
    bad = fl.tick(None, np.ones(2, dtype=bool), limits, rates, 0.01)
    assert bad.tolist() == [1] and np.isnan(fl.mu_hat[1])
    np.testing.assert_array_equal(limits[1], rows[1])
    assert limits[0, A] == 0.7 * TABLE.a_max(0.25)


def test_the_wheel_spin_inertia_is_the_mass_matrix_diagonal():
    """The estimate's J_i: the wheel body's inertia about its hinge axis plus the armature, which
    is the joint's diagonal of MuJoCo's mass matrix (the wheel's COM lies on its axis)."""
    import mujoco

    from ssmr_mj.model import RobotIds, home_data, wheel_spin_inertia

    model = load_model(SCENE)
    data = home_data(model)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)  # MuJoCo 4: (model, data, dst)
    ids = RobotIds.resolve(model)
    for b, d in zip(ids.wheel_bodies, ids.wheel_dofs, strict=True):
        assert wheel_spin_inertia(model, int(b), int(d)) == pytest.approx(full[d, d], rel=1e-12)


def test_without_a_gyro_the_limits_stay_fixed(tmp_path):
    """A robot with its table but without the estimate's gyro: fixed by default, estimate refused
    (the oracle, which reads no sensor, still runs)."""
    robot = tmp_path / "robot"
    robot.mkdir()
    src = models_dir() / "mms"
    xml = (src / "mms.xml").read_text()
    assert '<gyro name="imu_gyro"' in xml
    no_gyro = "\n".join(ln for ln in xml.splitlines() if "<gyro " not in ln)
    (robot / "mms.xml").write_text(no_gyro)
    shutil.copy(src / "scene.xml", robot / "scene.xml")
    shutil.copy(icr_boundary_dir() / "mms.csv", robot / "icr_boundary.csv")  # a user's table
    scene = robot / "scene.xml"
    assert _resolve(LimitsSection(), scene=scene).a_max_from == "fixed"
    assert _resolve(LimitsSection(a_max_from="oracle"), scene=scene).a_max_from == "oracle"
    with pytest.raises(InputError, match=r"reads the gyro 'imu_gyro'; the scene .* has none"):
        _resolve(LimitsSection(a_max_from="estimate"), scene=scene)
