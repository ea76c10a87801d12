"""Both layers inside MuJoCo: the CI checks on the ICR bounds that the users asked for (issue 4).

Each scenario runs once per session (module fixtures); every assertion below is checked at every
logged sample (10 ms) of that run, not on a summary the code could fake. The runs are shorter than
the scenarios' 60 s (``ICR_DURATIONS``) but hold what is hard in them: figure-eight, split-mu and
friction-patch run 32 s, one whole period of the reference (31.4 s: both lobes, both turning
directions, every crossing of the patch) after the launch from the paper's far start, which is
where the ICR comes closest to the wheelbase's ends; varying-mu runs 45 s, through both of its
friction steps (to 0.4 at 20 s, to 0.7 at 40 s). Measured on 2026-12-20 against the full 60 s
runs: the same smallest ICR margin in each scenario (6.5, 7.9, 3.7 and 4.5 mm), the same
rate-limit misses but in friction-patch (24 of 35), steady-window tracking errors within 0.006 m;
the steady window is the run's last third (t >= 21.3 s, 30 s) as in the full runs.

- p_Ix stays in the wheelbase [-b, a] (= the paper's [-a, b], a = b) wherever |omega| >= 0.1 rad/s
  (a, b read from the compiled model);
- |v_y| <= rho in the steady window (the last third);
- tracking stays bounded: err_pos_rms_steady <= 0.10 m, err_theta_max_steady <= 0.5 rad;
- the torque layer tracks its commands (omega_track_rms <= 0.1 rad/s, vx_track_rms <= 0.02 m/s);
- with scaling on, no velocity limit is exceeded by any command;
- and a negative control: with scaling off and an aggressive start the ICR does leave [-a, b], so
  the bound is not vacuous.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ssmr_mj.controllers.scaling import VelocityLimits
from ssmr_mj.metrics import ICR_OMEGA_MIN
from ssmr_mj.runner import RunResult, build, run
from ssmr_mj.scenario import InitialSection, load_scenario, with_overrides

#: scenario -> simulated time [s] of its run here (the module docstring says why these suffice).
ICR_DURATIONS = {"figure-eight": 32.0, "split-mu": 32.0, "varying-mu": 45.0, "friction-patch": 32.0}
ICR_SCENARIOS = list(ICR_DURATIONS)


@pytest.fixture(scope="module", params=ICR_SCENARIOS)
def icr_run(request: pytest.FixtureRequest) -> RunResult:
    sc = with_overrides(
        load_scenario(request.param), record=False, duration=ICR_DURATIONS[request.param]
    )
    assert sc.plant.kind == "mujoco"
    if request.param == "varying-mu":  # both steps in the run, the last in its steady window
        steps = sc.friction.all
        assert steps is not None and sc.steady_from_s <= max(steps.times) < sc.duration
    return run(sc)


def _bounds(result: RunResult) -> tuple[float, float]:
    return result.log.meta["icr_low"], result.log.meta["icr_high"]


def test_run_completes(icr_run: RunResult) -> None:
    assert not icr_run.diverged, icr_run.reason
    assert icr_run.metrics["duration_s"] == pytest.approx(icr_run.scenario.duration)


def test_icr_inside_wheelbase_at_every_turning_sample(icr_run: RunResult) -> None:
    log = icr_run.log
    lo, hi = _bounds(icr_run)
    a, b = -lo, hi
    assert a > 0 and b > 0
    omega = log["eta"][:, 0]
    turning = np.abs(omega) >= ICR_OMEGA_MIN
    assert turning.mean() > 0.5, "the run hardly turns: the ICR check would be vacuous"
    p = log["p_ix"][turning]
    worst = np.max(np.maximum(p - hi, lo - p))
    assert np.all((p >= lo) & (p <= hi)), f"p_Ix leaves [-a, b] by up to {worst:.4f} m"
    assert icr_run.metrics["icr_violation_fraction"] == 0.0


def test_lateral_skid_below_rho_in_steady_window(icr_run: RunResult) -> None:
    log = icr_run.log
    rho = icr_run.scenario.controller.transverse.rho
    steady = log["t"] >= icr_run.scenario.steady_from_s
    v_y = log["eta"][steady, 2]
    assert np.max(np.abs(v_y)) <= rho


def test_tracking_bounded(icr_run: RunResult) -> None:
    m = icr_run.metrics
    assert m["err_pos_rms_steady"] <= 0.10
    assert m["err_theta_max_steady"] <= 0.5


def test_torque_layer_tracks_commands(icr_run: RunResult) -> None:
    m = icr_run.metrics
    assert m["omega_track_rms"] <= 0.1
    assert m["vx_track_rms"] <= 0.02


def test_commands_within_limits_at_every_sample(icr_run: RunResult) -> None:
    sc = icr_run.scenario
    assert sc.limits.scaling
    lim: VelocityLimits = build(sc).limits
    omega, v_x = icr_run.log["eta_cmd"].T
    tol = 1e-9
    assert np.all(np.abs(v_x) <= lim.v_max * (1 + tol))
    assert np.all(np.abs(omega) <= lim.omega_max * (1 + tol))
    wheel = np.maximum(np.abs(v_x - lim.c * omega), np.abs(v_x + lim.c * omega)) / lim.r
    assert np.all(wheel <= lim.wheel_speed_max * (1 + tol))
    assert np.all(np.abs(v_x * omega) <= lim.a_max * (1 + tol))
    s = icr_run.log["s"]
    assert np.all((s > 0) & (s <= 1))


def test_command_rates_within_limits_except_the_counted_misses(icr_run: RunResult) -> None:
    """The scaled command changes by at most (alpha_max, accel_max) * control_dt per tick, except
    on the ticks the runner counted as rate-limit misses (reversals no s > 0 can smooth): at most
    2 % of the ticks of the scenario's full 60 s, the allowance of the full run (the misses come
    at the launch and in the first lap: the shorter run here has as many or fewer)."""
    sc = icr_run.scenario
    rates = build(sc).rates
    assert rates is not None, "the ICR scenarios run with rate limits"
    log = icr_run.log
    assert sc.rates.log_dt == sc.rates.control_dt  # one logged sample per tick
    step = np.abs(np.diff(log["eta_cmd"], axis=0))
    h = np.array([rates.alpha_max, rates.accel_max]) * sc.rates.control_dt
    over = np.any(step > h * (1 + 1e-9) + 1e-12, axis=1)
    misses = icr_run.metrics["rate_limit_misses"]
    assert over.sum() <= misses
    full_ticks = load_scenario(sc.name).duration / sc.rates.control_dt
    assert misses <= 0.02 * full_ticks, f"{misses} misses in {len(step)} ticks"


def test_negative_control_unscaled_aggressive_start_leaves_the_wheelbase() -> None:
    """Without scaling, from far away, the same loop drives the ICR out of [-a, b].

    This is what makes the ICR tests above meaningful: the bound can be violated by this
    robot model, and it is the velocity limitation that keeps it.
    """
    sc = load_scenario("figure-eight")
    sc = with_overrides(sc, scaling=False, record=False, duration=8.0)
    sc = dataclasses.replace(sc, initial=InitialSection(q=(np.pi, 2.5, -2.5)))
    result = run(sc)
    lo, hi = _bounds(result)
    omega = result.log["eta"][:, 0]
    p = result.log["p_ix"][np.abs(omega) >= ICR_OMEGA_MIN]
    assert np.any((p < lo) | (p > hi)), "the unscaled aggressive start kept the ICR inside"
    assert result.metrics["icr_violation_fraction"] > 0.0


def test_same_scenario_and_seed_give_identical_runs() -> None:
    sc = with_overrides(load_scenario("figure-eight"), duration=2.0, record=False)
    r1, r2 = run(sc), run(sc)
    for name, arr in r1.log.signals.items():
        np.testing.assert_array_equal(arr, r2.log.signals[name], err_msg=name)
    timing = {"wall_s", "real_time_factor", "compile_s"}
    assert {k: v for k, v in r1.metrics.items() if k not in timing} == {
        k: v for k, v in r2.metrics.items() if k not in timing
    }
