"""The ICR below the paper's friction range: the figure-eight with limits that follow the online
friction estimate (issue 10's targets), every assertion at every logged sample (10 ms).

One batch of four 60 s runs on MuJoCo (about 6 s here): constant mu 0.2 and 0.3 and a random
mu_i(t) per wheel in (0.2, 1) with ``a_max_from = "estimate"``, and the negative control, mu 0.2
with ``"fixed"`` (today's limit), which must leave the wheelbase: else the three above would
prove nothing.

- p_Ix stays in [-b, a] wherever |omega| >= ICR_OMEGA_MIN, and icr_violation_fraction is 0;
- the estimate is conservative at a uniform friction: from its start (0.25) it falls at the
  first turn or rises slowly, and is never above the true mu by more than 3 % (its median over the
  last half is above 0.85 mu: not uselessly low either);
- the limits in force are what ssmr_mj.limits says: a_max(t) = safety x the table's boundary at
  the friction logged in mu_limit (the same bits; a higher step climbed at its rate), |v_x omega|
  of every command below it, the
  command's rates below the rate limits x min(1, mu / 0.4) at every tick (missed ticks too), and
  |v_x| below v_max x the same factor, except while a command ramps down at the full rate to a
  v_max that has just fallen.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ssmr_mj.batch import build
from ssmr_mj.friction import Constant, RandomSchedule
from ssmr_mj.icr_boundary import icr_boundary_path, load_icr_boundary
from ssmr_mj.limits import MU_REF
from ssmr_mj.metrics import ICR_OMEGA_MIN
from ssmr_mj.paths import default_scene
from ssmr_mj.runner import RunResult, run_batch
from ssmr_mj.scenario import FrictionSection, Scenario, load_scenario, with_overrides

TABLE = load_icr_boundary(icr_boundary_path(default_scene()))


def _eight(name: str, friction: dict, mode: str) -> Scenario:
    sc = with_overrides(load_scenario("figure-eight"), record=False)
    assert sc.duration == 60.0 and sc.plant.kind == "mujoco"
    return dataclasses.replace(
        sc,
        name=name,
        friction=FrictionSection(all=friction, independent=True),
        limits=dataclasses.replace(sc.limits, a_max_from=mode),
    )


CASES = {
    "mu 0.2": (Constant(0.2), "estimate"),
    "mu 0.3": (Constant(0.3), "estimate"),
    "random mu_i in (0.2, 1)": (
        RandomSchedule(lo=0.2, hi=1.0, correlation_time=2.0),
        "estimate",
    ),
    "fixed, mu 0.2": (Constant(0.2), "fixed"),
}


@pytest.fixture(scope="module")
def runs() -> dict[str, RunResult]:
    scenarios = [_eight(name, fr, mode) for name, (fr, mode) in CASES.items()]
    return dict(zip(CASES, run_batch(scenarios), strict=True))


def _outside(r: RunResult) -> np.ndarray:
    lo, hi = r.log.meta["icr_low"], r.log.meta["icr_high"]
    turning = np.abs(r.log["eta"][:, 0]) >= ICR_OMEGA_MIN
    p = r.log["p_ix"]
    return turning & ((p < lo) | (p > hi))


@pytest.mark.parametrize("case", ["mu 0.2", "mu 0.3", "random mu_i in (0.2, 1)"])
def test_the_icr_stays_inside_below_the_paper_range(runs, case):
    r = runs[case]
    assert not r.diverged, r.reason
    assert r.metrics["a_max_from"] == "estimate"
    turning = np.abs(r.log["eta"][:, 0]) >= ICR_OMEGA_MIN
    assert turning.mean() > 0.5, "the run hardly turns: the check would be vacuous"
    out = _outside(r)
    assert not out.any(), f"p_Ix left [-b, a] at t = {r.log['t'][out][:5]} s"
    assert r.metrics["icr_violation_fraction"] == 0.0


def test_negative_control_the_fixed_limit_leaves_the_wheelbase_at_mu_0_2(runs):
    r = runs["fixed, mu 0.2"]
    assert r.metrics["a_max_from"] == "fixed"
    assert _outside(r).any()
    assert r.metrics["icr_violation_fraction"] > 0.0
    assert r.metrics["vx_omega_limit"] == pytest.approx(0.8 * TABLE.a_max(0.4))
    assert np.all(r.log["a_max"] == r.metrics["vx_omega_limit"])  # one number, the whole run


@pytest.mark.parametrize("case", ["mu 0.2", "mu 0.3"])
def test_the_estimate_is_conservative_at_a_uniform_friction(runs, case):
    r = runs[case]
    mu = r.log["mu"][:, 0]
    mu_hat = r.log["mu_hat"]
    start = r.scenario.limits.friction_estimate.mu_start
    first = 0
    if start > mu[0]:  # it starts above this friction: the first turn must bring it down
        first = int(np.argmax(mu_hat < start))
        assert 0 < first and r.log["t"][first] < 1.0, "the first turn did not bring it down"
    assert np.all(mu_hat[first:] <= 1.03 * mu[first:])
    late = r.log["t"] >= 30.0
    assert np.median(mu_hat[late] / mu[late]) > 0.85  # and not uselessly low


@pytest.mark.parametrize("case", ["mu 0.2", "mu 0.3", "random mu_i in (0.2, 1)"])
def test_the_limits_in_force_follow_the_estimate(runs, case):
    r = runs[case]
    log = r.log
    sc = r.scenario
    ceiling = build(sc).limits
    mu_used = log["mu_limit"]
    np.testing.assert_array_equal(mu_used, log["mu_hat"])  # estimate mode: the estimate
    a_max = log["a_max"]
    step = np.array([sc.limits.safety * TABLE.a_max(max(m, float(TABLE.mu[0]))) for m in mu_used])
    # the table's step at mu, taken at once when lower, climbed at a_rise when higher
    slope = np.max(np.diff(TABLE.limit) / np.diff(TABLE.mu))
    a_rise = sc.limits.safety * slope * sc.limits.friction_estimate.rise_rate
    dt = sc.rates.control_dt
    want = step.copy()
    for k in range(1, len(want)):
        if step[k] > want[k - 1]:
            want[k] = min(step[k], want[k - 1] + a_rise * dt)
    np.testing.assert_array_equal(a_max, want)
    assert np.all(a_max <= step) and np.all(a_max <= ceiling.a_max)
    assert np.mean(a_max == step) > 0.75  # on the step most of the time, climbing the rest
    omega, v_x = log["eta_cmd"].T
    assert np.all(np.abs(v_x * omega) <= a_max * (1 + 1e-9))
    f = np.minimum(1.0, mu_used / MU_REF)
    h = np.column_stack([sc.limits.alpha_max * f, sc.limits.accel_max * f]) * dt
    step = np.abs(np.diff(log["eta_cmd"], axis=0))
    assert np.all(step <= h[1:] * (1 + 1e-9) + 1e-15), "a command stepped beyond the rates"
    v_max = ceiling.v_max * f
    within = np.abs(v_x) <= v_max * (1 + 1e-12)
    ramping = np.zeros_like(within)
    ramping[1:] = np.abs(v_x[1:]) <= np.abs(v_x[:-1]) - h[1:, 1] * (1 - 1e-9)
    assert np.all(within | ramping)
    assert within.mean() > 0.99
