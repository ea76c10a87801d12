"""The stability-boundary experiment's core on the MuJoCo plant: one short, slow circle.

At |v_x omega| = 0.25 m/s^2 (far below the corrected friction bound mu g) the ICR must stay inside
the wheelbase [-a, b] at every steady sample, every wheel must carry load in >= 95 % of the steps,
and the vertical contact forces must carry the robot's weight.
"""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from ssmr_mj.errors import InputError

# a study script of the source checkout (studies/ is not shipped in the wheel)
_STUDY = Path(__file__).resolve().parent.parent / "studies" / "stability_boundary.py"
_SPEC = importlib.util.spec_from_file_location("_stability_boundary", _STUDY)
sb = importlib.util.module_from_spec(_SPEC)
sys.modules[_SPEC.name] = sb  # dataclasses look their module up by name
_SPEC.loader.exec_module(sb)


@pytest.fixture(scope="module")
def plant():
    from ssmr_mj.plant import MujocoPlant

    return MujocoPlant()


def test_slow_circle_keeps_icr_inside_and_wheels_loaded(plant) -> None:
    params = sb.BoundaryParams(hold_s=2.5, steady_frac=0.4)
    mu, level = 0.7, 0.25
    pi = sb.fresh(plant, mu, params)
    w, v = sb.circle_command(level, params.radius)
    assert math.isclose(w * v, level) and math.isclose(v / w, params.radius)
    r = sb.hold_level(plant, pi, mu, w, v, params)
    geo = plant.geometry
    assert r.reached and abs(r.level_achieved - level) < 0.05 * level
    assert abs(r.omega_mean - w) < 0.03 * w and abs(r.vx_mean - v) < 0.03 * v
    assert -geo.a <= r.p_ix_min <= r.p_ix_max <= geo.b and not r.left
    assert min(r.load_fraction) >= 0.95, r.load_fraction
    assert r.vy_max_abs == pytest.approx(max(abs(r.p_ix_min), abs(r.p_ix_max)) * w, rel=0.05)
    # the floor carries the weight: mean total normal force = m g over a further 0.2 s
    n_sum = []
    for _ in range(200):
        m = plant.measure()
        plant.set_torques(*pi(w, v, float(m.eta[0]), float(m.eta[1]))[:2])
        plant.step()
        n_sum.append(plant.measure().normal_force.sum())
    assert np.mean(n_sum) == pytest.approx(geo.m * geo.g, rel=0.03)


def test_turn_on_the_spot_keeps_wheels_loaded(plant) -> None:
    params = sb.BoundaryParams(hold_s=1.5, steady_frac=0.4, spot_omega=1.5)
    pi = sb.fresh(plant, 0.7, params)
    r = sb.hold_level(plant, pi, 0.7, params.spot_omega, 0.0, params)
    geo = plant.geometry
    assert abs(r.omega_mean - 1.5) < 0.05 * 1.5 and abs(r.vx_mean) < 0.01
    assert -geo.a <= r.p_ix_min <= r.p_ix_max <= geo.b
    assert min(r.load_fraction) >= 0.95, r.load_fraction


def test_velocity_pi_limits_and_holds_its_integrators() -> None:
    g = sb.PIGains(kp_v=10.0, ki_v=5.0, kp_w=2.0, ki_w=1.0)
    pi = sb.VelocityPI(g, side_max=8.0, dt=0.01)
    # small error: unsaturated, the exact PI law, integrators advance by e dt
    tl, tr, sat = pi(0.1, 0.2, 0.0, 0.0)
    assert not sat
    assert tl + tr == pytest.approx(10.0 * 0.2) and tr - tl == pytest.approx(2.0 * 0.1)
    assert pi.int_v == pytest.approx(0.002) and pi.int_w == pytest.approx(0.001)
    # huge error: limited to +-side_max, integrators frozen (anti-windup), flag raised
    iv, iw = pi.int_v, pi.int_w
    for _ in range(100):
        tl, tr, sat = pi(50.0, 10.0, 0.0, 0.0)
        assert sat and max(abs(tl), abs(tr)) <= 8.0
    assert (pi.int_v, pi.int_w) == (iv, iw)


def test_params_reject_bad_values() -> None:
    with pytest.raises(InputError, match=r"BoundaryParams\.levels: must be strictly increasing"):
        sb.BoundaryParams(levels=(0.5, 0.5))
    with pytest.raises(InputError, match=r"BoundaryParams\.radius"):
        sb.BoundaryParams(radius=float("nan"))
    with pytest.raises(InputError, match=r"BoundaryParams\.mus"):
        sb.BoundaryParams(mus=(0.7, -1.0))
