"""The online friction estimate (controllers.friction_estimate) against its mathematics.

- the balance (*): g(mu) is the formula, increasing and concave; the kernel's bisection inverts it
  to the last bits of scipy's brentq, and its two edge cases (mu_0, no root) are what they say;
- on an exactly modelled skid turn (yaw dynamics integrated step by step with isotropic Coulomb
  tyres of a known mu, a DC motor at its voltage limit) the estimate is that mu, to 1e-12;
- conservative: it falls at once, rises at rise_rate, and holds without excitation (standing
  still, driving straight, slow turns, a moment that does not resist the turn);
- a non-finite measurement makes that robot's estimate NaN for good, and the others carry on with
  the bits they have alone.

Robot numbers here are test data with a != b (the testbed reads them from the MJCF).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ssmr_mj.controllers.errors import ControllerError
from ssmr_mj.controllers.friction_estimate import (
    MU_CAP,
    ROW,
    FrictionEstimateParams,
    FrictionEstimatorBatch,
    friction_from_moment,
    lateral_moment_bound,
)
from ssmr_mj.controllers.reduced_dynamics import static_loads

A, B, C, R, M, I, G = 0.09, 0.06, 0.125, 0.0625, 14.0, 0.12, 9.81  # noqa: E741
J = 0.003  # wheel spin inertia [kg m^2]
TMAX, W0 = 4.0, 15.0
XS = np.array([A, -B, -B, A])
YS = np.array([C, C, -C, -C])
LOADS = static_loads(A, B, M, G)
DT, TICK = 1e-3, 1e-2


def make(params: list[FrictionEstimateParams]) -> FrictionEstimatorBatch:
    return FrictionEstimatorBatch(
        params, I=I, wheel_x=XS, wheel_y=YS, r=R, wheel_inertia=J, loads=LOADS, tau_max=TMAX,
        no_load_speed=W0,
    )  # fmt: skip


def delivered(tau: np.ndarray, w: np.ndarray) -> np.ndarray:
    """The DC motor at its voltage limit (what MuJoCo's dcmotor delivers)."""
    return np.clip(
        tau, np.maximum(-TMAX, -TMAX * (1 + w / W0)), np.minimum(TMAX, TMAX * (1 - w / W0))
    )


# ------------------------------------------------------------------ the balance


def test_lateral_moment_bound_is_the_formula_increasing_and_concave():
    rng = np.random.default_rng(0)
    est = make([FrictionEstimateParams()])
    for _ in range(200):
        fx = rng.uniform(-8, 8, 4)
        mu0 = np.max(np.abs(fx) / LOADS)
        mus = np.linspace(mu0, mu0 + 1.5, 31)
        g = np.array([lateral_moment_bound(m, fx, LOADS, XS) for m in mus])
        want = [np.sum(np.abs(XS) * np.sqrt(np.maximum((m * LOADS) ** 2 - fx**2, 0))) for m in mus]
        np.testing.assert_allclose(g, want, rtol=1e-14)
        assert np.all(np.diff(g) > 0)
        assert np.all(np.diff(g, 2) <= 1e-9)  # concave
        # the kernel's g is the same formula
        k = est.lateral_moment(np.array([mus[7]]), fx[None])[0]
        assert k == pytest.approx(g[7], rel=1e-15)


def test_solve_inverts_the_balance_and_names_its_edge_cases():
    rng = np.random.default_rng(1)
    n = 64
    est = make([FrictionEstimateParams()] * n)
    fx = rng.uniform(-5, 5, (n, 4))
    mu0 = np.max(np.abs(fx) / LOADS, axis=1)
    mu = mu0 + rng.uniform(0.01, 1.2, n)
    moment = est.lateral_moment(mu, fx)
    got = est.solve(moment, fx)
    np.testing.assert_allclose(got, mu, rtol=1e-12)
    for i in range(n):  # the same root as scipy's brentq
        assert got[i] == pytest.approx(friction_from_moment(moment[i], fx[i], LOADS, XS), rel=1e-12)
    # a moment below what mu_0 already carries: mu_0, the bound of the longitudinal forces alone
    low = est.lateral_moment(mu0, fx) * 0.5
    np.testing.assert_array_equal(est.solve(low, fx), mu0)
    # more than any friction up to MU_CAP can carry: no information
    high = est.lateral_moment(np.full(n, MU_CAP), fx) * 1.01
    assert np.all(np.isnan(est.solve(high, fx)))


# ------------------------------------------------------------------ a modelled skid turn


def skid_turn(mu: float, omega0: float, steps: int, *, boost: float = 0.0, drift: float = 0.999,
              resist: bool = True):  # fmt: skip
    """Gyro, wheel speeds and side torques of a robot turning on isotropic Coulomb tyres of
    friction mu: every wheel slides, its lateral force is sqrt((mu N)^2 - F_x^2) resisting the turn,
    and the yaw rate obeys I omega' = M_lon + M_lat, integrated over each step exactly as the
    estimate differences it. The longitudinal forces are constant (constant wheel speeds, torques
    held), -F on the left and +F on the right; their moment cancels ``drift`` of the lateral one.
    With ``boost`` [N m] the right side asks for that much more than its motors deliver: their
    wheels spin where the voltage limit is exactly the torque delivered."""
    f = 0.0
    for _ in range(200):  # 4 c F = drift * g(mu; F), a contraction
        fx = np.array([-f, -f, f, f])
        f = drift * lateral_moment_bound(mu, fx, LOADS, XS) / (4 * C)
    fx = np.array([-f, -f, f, f])
    assert lateral_moment_bound(mu, fx, LOADS, XS) * drift == pytest.approx(4 * C * f, rel=1e-12)
    tau_w = R * fx  # delivered per wheel (no wheel acceleration)
    w = np.full(4, 3.0)
    if boost:
        w[2:] = W0 * (1.0 - tau_w[2] / TMAX)  # TMAX (1 - w / W0) = the torque delivered
    assert np.allclose(delivered(tau_w, w), tau_w), "the test's torques must be deliverable"
    cmd = np.array([2 * tau_w[0], 2 * tau_w[2] + boost])
    if boost:
        assert np.allclose(delivered(np.full(2, cmd[1] / 2), w[2:]), tau_w[2:])
    m_lon = float(np.sum(-YS * fx))
    m_lat = lateral_moment_bound(mu, fx, LOADS, XS) * (-1.0 if resist else 1.0)
    om = np.empty(steps)
    om[0] = omega0
    for j in range(1, steps):  # signs for omega > 0: the lateral moment resists
        om[j] = om[j - 1] + DT * (m_lon + math.copysign(1.0, om[j - 1]) * m_lat) / I
    return om, w, cmd


def drive(est, om, w, cmd, ticks_every=10, until=None):
    """Feed the estimate step by step (as the loop does), updating at the ticks."""
    n = est.n
    imu = np.zeros((n, 2))
    ws = np.zeros((n, 4))
    tau = np.zeros((n, 2))
    act = np.ones(n, dtype=bool)
    step = est.bind(imu, 1, ws, tau, DT, act)
    trace = []
    for j in range(len(om) if until is None else until):
        if j % ticks_every == 0:
            est.update(TICK, act)
            trace.append(est.mu_hat.copy())
        imu[:, 1] = om[j]
        ws[:] = w
        tau[:] = cmd
        step()
    return np.array(trace)


@pytest.mark.parametrize("mu", [0.15, 0.3, 0.7, 1.0])
def test_a_modelled_skid_turn_gives_its_friction(mu):
    om, w, cmd = skid_turn(mu, 1.0, 2000)
    assert om[-1] > 0.3  # excited throughout
    est = make([FrictionEstimateParams(mu_start=2.0)])
    trace = drive(est, om, w, cmd)
    # it fell at the first excited tick, to the friction, and stays there
    assert trace[0, 0] == 2.0
    np.testing.assert_allclose(trace[2:, 0], mu, rtol=1e-12)
    assert est.raw[0] == pytest.approx(mu, rel=1e-12) and est.excited[0] == 1.0


def test_the_motor_voltage_limit_is_modelled():
    """Commanded torque beyond what the DC motor delivers at its speed: the estimate uses what is
    delivered (an estimate from the command would be far off)."""
    mu = 0.4
    om, w, cmd = skid_turn(mu, 1.0, 1500, boost=1.5)
    est = make([FrictionEstimateParams(mu_start=2.0)])
    trace = drive(est, om, w, cmd)
    np.testing.assert_allclose(trace[2:, 0], mu, rtol=1e-12)


def test_it_falls_at_once_and_rises_at_rise_rate():
    mu = 0.3
    om, w, cmd = skid_turn(mu, 1.0, 3000)
    rate = 0.2
    est = make([FrictionEstimateParams(mu_start=0.1, rise_rate=rate)])
    trace = drive(est, om, w, cmd)[:, 0]
    rise = np.diff(trace)
    n_up = int((mu - 0.1) / (rate * TICK))
    assert np.all(rise >= -1e-15)
    assert np.all(rise <= rate * TICK * (1 + 1e-9))
    # from the first excited tick on it climbs at exactly rise_rate, then stays on the friction
    np.testing.assert_allclose(trace[:n_up], 0.1 + rate * TICK * np.arange(n_up), rtol=1e-9)
    assert trace[n_up + 2] == pytest.approx(mu, rel=1e-12)
    np.testing.assert_allclose(trace[n_up + 2 :], mu, rtol=1e-12)


@pytest.mark.parametrize(
    "case",
    ["standing still", "slow turn", "not resisting"],
)
def test_without_excitation_it_holds(case):
    start = 0.55
    est = make([FrictionEstimateParams(mu_start=start, omega_min=0.3)])
    steps = 1500
    if case == "standing still":
        om, w, cmd = np.zeros(steps), np.zeros(4), np.zeros(2)
    elif case == "slow turn":  # a turn below omega_min, its moments balanced
        om, w, cmd = skid_turn(0.2, 0.2, steps, drift=1.0)
        assert np.all(np.abs(om) < 0.3)
    else:  # a lateral moment pushing the turn on: not what sliding tyres do
        om, w, cmd = skid_turn(0.2, 1.0, steps, resist=False)
    trace = drive(est, om, w, cmd)
    np.testing.assert_array_equal(trace[:, 0], start)
    assert est.excited[0] == 0.0 and np.isnan(est.raw[0])


def test_a_non_finite_measurement_is_nan_for_good_and_stays_alone():
    mu = 0.5
    om, w, cmd = skid_turn(mu, 1.0, 1200)
    bad = om.copy()
    bad[400] = np.nan
    alone = make([FrictionEstimateParams(mu_start=1.0)])
    ref = drive(alone, om, w, cmd)
    pair = make([FrictionEstimateParams(mu_start=1.0)] * 2)
    n = 2
    imu = np.zeros((n, 2))
    ws = np.zeros((n, 4))
    tau = np.zeros((n, 2))
    act = np.ones(n, dtype=bool)
    step = pair.bind(imu, 1, ws, tau, DT, act)
    trace = []
    for j in range(len(om)):
        if j % 10 == 0:
            pair.update(TICK, act)
            trace.append(pair.mu_hat.copy())
        imu[:, 1] = (om[j], bad[j])
        ws[:] = w
        tau[:] = cmd
        step()
    trace = np.array(trace)
    np.testing.assert_array_equal(trace[:, 0], ref[:, 0])  # the other robot: its own bits
    assert np.all(np.isfinite(trace[:41, 1])) and np.all(np.isnan(trace[41:, 1]))


def test_bad_settings_and_arguments_are_refused():
    with pytest.raises(ControllerError, match="filter_time must be > 0"):
        FrictionEstimateParams(filter_time=0.0)
    with pytest.raises(ControllerError, match="rise_rate must be > 0"):
        FrictionEstimateParams(rise_rate=-1.0)
    with pytest.raises(ControllerError, match="omega_min must be >= 0"):
        FrictionEstimateParams(omega_min=-0.1)
    with pytest.raises(ControllerError, match="mu_start must be <= 10"):
        FrictionEstimateParams(mu_start=11.0)
    with pytest.raises(ControllerError, match="loads must be > 0"):
        FrictionEstimatorBatch(
            [FrictionEstimateParams()], I=I, wheel_x=XS, wheel_y=YS, r=R, wheel_inertia=J,
            loads=[1.0, 0.0, 1.0, 1.0], tau_max=TMAX, no_load_speed=W0,
        )  # fmt: skip
    est = make([FrictionEstimateParams()])
    act = np.ones(1, dtype=bool)
    with pytest.raises(ControllerError, match="yaw-rate column must be in"):
        est.bind(np.zeros((1, 3)), 3, np.zeros((1, 4)), np.zeros((1, 2)), DT, act)
    with pytest.raises(ControllerError, match="wheel_speed must have shape"):
        est.bind(np.zeros((1, 3)), 2, np.zeros((1, 3)), np.zeros((1, 2)), DT, act)
    est.step(np.zeros((1, 3)), 2, np.zeros((1, 4)), np.zeros((1, 2)), DT, act)
    with pytest.raises(ControllerError, match="dt must stay"):
        est.step(np.zeros((1, 3)), 2, np.zeros((1, 4)), np.zeros((1, 2)), 2 * DT, act)


def test_the_named_row_is_the_packed_columns():
    """The kernels' record (ROW) and the float views state, prm are one memory: the model lands
    in its named fields, reset starts mu_hat at mu_start, and the first step sets the filters'
    pole alpha = exp(-dt / filter_time)."""
    est = make([FrictionEstimateParams(mu_start=0.4), FrictionEstimateParams(filter_time=0.1)])
    rows = est._rows
    assert rows.dtype == ROW and ROW.itemsize == 8 * (est.state.shape[1] + est.prm.shape[1])
    assert np.array_equal(rows["loads"][1], LOADS) and np.array_equal(rows["x"][0], XS)
    assert np.array_equal(rows["y"][1], YS) and tuple(rows["j"][0]) == (J,) * 4
    assert (rows["inertia"][0], rows["r"][0], rows["tau_max"][1], rows["w0"][1]) == (I, R, TMAX, W0)
    assert est.mu_hat.tolist() == [0.4, 0.25] and np.isnan(est.raw).all()
    one = np.ones(2, dtype=bool)
    est.step(np.zeros((2, 3)), 2, np.zeros((2, 4)), np.zeros((2, 2)), DT, one)
    assert rows["alpha"].tolist() == [math.exp(-DT / 0.05), math.exp(-DT / 0.1)]
    assert rows["started"].tolist() == [1.0, 1.0]
