"""The backstepping torque layer on the reduced model (11)-(12): Lyapunov decrease, bounds, filter.

Robot numbers here are test data for the plain-numpy model (the testbed reads them from the MJCF).
"""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest

from controllers.backstepping import (
    BacksteppingParams,
    BacksteppingTorque,
    CommandFilter,
    saturate_sides,
)
from controllers.errors import ControllerError
from controllers.reduced_dynamics import ReducedDynamics, ReducedParams

GEO = {"a": 0.09, "b": 0.06, "c": 0.125, "r": 0.0625, "m": 14.0, "I": 0.12, "g": 9.81}
DT = 1e-3  # physics step [s]
CONTROL_DT = 0.01  # kinematic update period [s] (zero-order hold)
NO_ADAPTATION = {"gamma_omega": 0.0, "gamma_v": 0.0, "gamma_mu": 0.0}


def make_layer(params: BacksteppingParams, tau_side_max: float = 1000.0) -> BacksteppingTorque:
    g = GEO
    return BacksteppingTorque(
        params, g["m"], g["I"], g["c"], g["r"], tau_side_max, a=g["a"], b=g["b"], g=g["g"]
    )


def make_plant(**kw) -> ReducedDynamics:
    return ReducedDynamics(ReducedParams(**GEO, **kw))


def run(layer, plant, command, duration, eta0=None, cross=None, substeps=2):
    """Close the loop; command(t) is sampled every CONTROL_DT and held. Returns a dict of arrays."""
    n = round(duration / DT)
    eta = np.zeros(3) if eta0 is None else np.array(eta0, dtype=float)
    keys = ("t", "eta", "e", "ref", "tau", "req", "sat", "dhat", "mu", "Q", "u")
    log = {k: [] for k in keys}
    eta_d = command(0.0)
    for k in range(n):
        t = k * DT
        if k % round(CONTROL_DT / DT) == 0:
            eta_d = np.asarray(command(t), dtype=float)
        c = None if cross is None else cross(k, eta)
        out = layer.torques(eta, eta_d, DT, c)
        log["t"].append(t)
        log["eta"].append(eta.copy())
        log["e"].append(out.error)
        log["ref"].append(out.eta_ref)
        log["tau"].append((out.tau_L, out.tau_R))
        log["req"].append((out.tau_L_request, out.tau_R_request))
        log["sat"].append(out.saturated)
        log["dhat"].append(out.estimate)
        log["mu"].append(out.mu_hat)
        log["Q"].append(plant.generalized_resistance(eta))
        log["u"].append(layer.torques_to_force(out.tau_L, out.tau_R))
        eta = plant.step(eta, out.tau_L, out.tau_R, DT, substeps=substeps)
    return {k: np.array(v) for k, v in log.items()}


def smooth_command(t: float) -> np.ndarray:
    return np.array([0.8 * math.sin(1.3 * t) + 0.3, 0.4 + 0.2 * math.sin(0.9 * t)])


def step_command(t: float) -> np.ndarray:
    return np.array([0.6 if t < 0.6 else -0.5, 0.3 if t < 0.9 else 0.6])


# --- the command filter --------------------------------------------------------------------


def test_filter_matches_exact_step_response_and_its_derivative():
    w = 25.0
    f = CommandFilter(w)
    f.reset(np.zeros(2))
    u = np.array([1.5, -0.7])
    xs, xds = [], []
    for _ in range(300):
        xs.append(f.x.copy())
        xds.append(f.xd.copy())
        f.advance(u, DT)
    t = np.arange(300)[:, None] * DT
    x_exact = u * (1.0 - (1.0 + w * t) * np.exp(-w * t))
    xd_exact = u * (w * w * t * np.exp(-w * t))
    np.testing.assert_allclose(np.array(xs), x_exact, atol=1e-12)
    np.testing.assert_allclose(np.array(xds), xd_exact, atol=1e-10)


def test_filter_derivative_vs_finite_differences_under_held_steps():
    f = CommandFilter(25.0)
    f.reset(np.zeros(2))
    rng = np.random.default_rng(3)
    xs, xds = [], []
    u = np.zeros(2)
    for k in range(600):
        if k % 10 == 0:
            u = rng.uniform(-1.0, 1.0, 2)
        xs.append(f.x.copy())
        xds.append(f.xd.copy())
        f.advance(u, DT)
    x, xd = np.array(xs), np.array(xds)
    # Over each step the input is held, x is smooth inside it: the increment equals the
    # trapezoid of x' up to dt^3 w^3 |u| / 12.
    inc = x[1:] - x[:-1]
    trap = 0.5 * DT * (xd[1:] + xd[:-1])
    assert np.max(np.abs(inc - trap)) < DT**3 * 25.0**3 * 2.0 / 12.0 * 4
    assert np.max(np.abs(inc)) > 1e-4  # the filter moved


# --- the nominal resistance ----------------------------------------------------------------


def test_nominal_moment_inside_wheelbase_is_the_derived_closed_form():
    params = dataclasses.replace(BacksteppingParams(), v_eps=1e-7)
    layer = make_layer(params)
    a, b, m, g = GEO["a"], GEO["b"], GEO["m"], GEO["g"]
    rng = np.random.default_rng(0)
    for _ in range(50):
        omega = rng.choice([-1, 1]) * rng.uniform(0.2, 2.0)
        p_ix = rng.uniform(-b * 0.95, a * 0.95)  # ICR between the axles x = -b, +a
        eta = np.array([omega, rng.uniform(-1, 1), -p_ix * omega])
        q = layer.nominal_resistance(eta)
        expected = -params.mu_nom * (2 * a * b / (a + b)) * m * g * np.sign(omega)
        assert q[0] == pytest.approx(expected, rel=1e-9)
        assert q[1] == pytest.approx(m * eta[2] * eta[0], rel=1e-9)


def test_coulomb_moment_is_the_cross_product_of_the_contact_forces():
    plant = make_plant(mu=(0.5, 0.9, 0.7, 0.6), f_roll=(0.02, 0.03, 0.01, 0.04))
    rng = np.random.default_rng(1)
    for _ in range(20):
        eta = rng.uniform(-1, 1, 3)
        m_r, f_rx, f_ry = plant.resistive(eta)
        moment, fx_sum, fy_sum = 0.0, 0.0, 0.0
        for i in range(4):
            p = np.array([plant.x[i], plant.y[i], 0.0])
            v = np.array([eta[1], eta[2], 0.0]) + np.cross([0, 0, eta[0]], p)
            n = plant.normal[i]
            f = np.array(
                [
                    -plant.f_roll[i] * n * math.tanh(v[0] / 0.01),
                    -plant.mu[i] * n * math.tanh(v[1] / 0.01),
                    0.0,
                ]
            )
            moment += np.cross(p, f)[2]
            fx_sum += f[0]
            fy_sum += f[1]
        assert m_r == pytest.approx(moment, abs=1e-12)
        assert (f_rx, f_ry) == pytest.approx((fx_sum, fy_sum), abs=1e-12)
    n = plant.normal  # N_i = gamma_i m g / 2 carry the weight and balance the pitch moment
    assert n.sum() == pytest.approx(GEO["m"] * GEO["g"])
    assert GEO["a"] * (n[0] + n[3]) == pytest.approx(GEO["b"] * (n[1] + n[2]))


def test_reduced_model_power_balance_while_coasting():
    """Zero torques: dT/dt = sum_i F_i . v_i <= 0 (Coriolis does no work), by finite differences."""
    plant = make_plant(mu=(0.5, 0.9, 0.7, 0.6), f_roll=(0.02, 0.03, 0.01, 0.04))
    M3 = np.array([GEO["I"], GEO["m"], GEO["m"]])
    eta = np.array([1.5, 0.8, 0.2])
    for _ in range(300):
        nxt = plant.step(eta, 0.0, 0.0, DT, substeps=4)
        d_t = 0.5 * np.sum(M3 * nxt**2) - 0.5 * np.sum(M3 * eta**2)
        power = []
        for x in (eta, nxt):
            v_x = x[1] - x[0] * plant.y
            v_y = x[2] + x[0] * plant.x
            f_x = -plant.f_roll * plant.normal * np.tanh(v_x / 0.01)
            f_y = -plant.mu * plant.normal * np.tanh(v_y / 0.01)
            power.append(np.sum(f_x * v_x + f_y * v_y))
        assert max(power) <= 0.0
        assert d_t == pytest.approx(0.5 * DT * sum(power), rel=1e-2, abs=1e-9)  # trapezoid
        eta = nxt
    assert np.abs(eta[0]) < 1.5 and np.abs(eta[1]) < 0.8


def test_reduced_params_are_validated():
    with pytest.raises(ControllerError, match="mu"):
        ReducedParams(**GEO, mu=(0.5, 0.0, 0.5, 0.5))
    with pytest.raises(ControllerError, match="f_roll"):
        ReducedParams(**GEO, f_roll=(0.0, 0.0, -0.1, 0.0))
    with pytest.raises(ControllerError, match="v_eps"):
        ReducedParams(**GEO, v_eps=0.0)


# --- Lyapunov decrease ---------------------------------------------------------------------


def test_error_energy_decreases_outside_boundary_layer_with_exact_nominal_model():
    params = dataclasses.replace(BacksteppingParams(), **NO_ADAPTATION)
    layer = make_layer(params)
    plant = make_plant(mu=(params.mu_nom,) * 4)  # nominal model exact
    layer.reset(eta_ref=np.array([0.0, 0.0]))
    eta0 = np.array([1.2, -0.6, 0.0])  # start far from the filter
    log = run(layer, plant, step_command, 1.0, eta0=eta0, substeps=1)
    e = log["e"]
    M = np.array([GEO["I"], GEO["m"]])
    w = 0.5 * np.sum(M * e * e, axis=1)
    outside = np.any(np.abs(e) > np.array([params.eps_omega, params.eps_v]), axis=1)[:-1]
    assert outside.sum() > 50
    dw = np.diff(w)
    assert np.all(dw[outside] < 0.0)
    # derivation check: dW/dt = -e^T M K e - e^T k_r tanh(e / eps), trapezoid along the run
    kk = np.array([params.k_omega, params.k_v])
    kr = np.array([params.k_r_omega, params.k_r_v])
    eps = np.array([params.eps_omega, params.eps_v])
    wdot = -np.sum(M * kk * e * e, axis=1) - np.sum(e * kr * np.tanh(e / eps), axis=1)
    pred = 0.5 * DT * (wdot[1:] + wdot[:-1])
    big = outside & (np.abs(pred) > 1e-3 * np.max(np.abs(pred)))
    np.testing.assert_allclose(dw[big], pred[big], rtol=0.05)
    assert not np.any(log["sat"])


def test_cross_term_makes_the_composite_lyapunov_function_decrease():
    """Artificial kinematic layer z-dot = -Kz z + G e, V = 1/2 z^T z, cross = G^T z.

    Derived: d/dt (V + 1/2 e^T M e) = -z^T Kz z - e^T M K e - e^T k_r tanh(e / eps).
    """
    params = dataclasses.replace(BacksteppingParams(), **NO_ADAPTATION)
    kz = np.array([2.0, 1.5, 3.0])
    gm = 8.0 * np.array([[2.0, 0.0], [0.0, 3.0], [1.0, -1.5]])
    M = np.array([GEO["I"], GEO["m"]])
    cmd = np.array([0.4, 0.2])

    def closed_loop(with_cross: bool, dt: float):
        layer = make_layer(params)
        plant = make_plant(mu=(params.mu_nom,) * 4)
        layer.reset(eta_ref=cmd)
        z = np.array([-1.0, 1.0, -0.5])  # chosen so that z^T G e > 0 at the start
        eta = np.array([0.0, 0.2, 0.0])
        ws, wdots = [], []
        for _ in range(round(0.5 / dt)):
            e = eta[:2] - layer.filter.x
            out = layer.torques(eta, cmd, dt, gm.T @ z if with_cross else None)
            assert np.array_equal(out.error, e)
            ws.append(0.5 * z @ z + 0.5 * np.sum(M * e * e))
            wdots.append(
                -np.sum(kz * z * z)
                - np.sum(M * layer.K * e * e)
                - np.sum(e * layer.k_r * np.tanh(e / layer.eps))
            )
            eta_next = plant.step(eta, out.tau_L, out.tau_R, dt, substeps=1)
            e_next = eta_next[:2] - layer.filter.x
            # z by the trapezoid rule, implicit in z
            z = (z + 0.5 * dt * (-kz * z + gm @ e + gm @ e_next)) / (1.0 + 0.5 * dt * kz)
            eta = eta_next
        w, wdot = np.array(ws), np.array(wdots)
        dw = np.diff(w)
        pred = 0.5 * dt * (wdot[1:] + wdot[:-1])
        return dw, np.max(np.abs(dw - pred)) / np.max(np.abs(pred))

    dw, resid = closed_loop(True, DT)
    assert np.all(dw < 0.0)
    assert resid < 0.15
    # finite-difference check of the derivation: the residual is the sampling error, O(dt)
    _, resid_fine = closed_loop(True, DT / 4)
    assert resid_fine < 0.5 * resid
    # without the cancellation the coupling makes W grow: the test can tell
    dw_nc, resid_nc = closed_loop(False, DT)
    assert np.any(dw_nc > 0.0)
    assert resid_nc > 1.0


def test_adaptive_lyapunov_function_decreases_and_estimates_converge():
    """Friction mu = 0.5 (mu_nom 0.7) and a constant offset d: the regressor form is exact."""
    params = BacksteppingParams()
    layer = make_layer(params)
    mu_true = 0.5
    offset = np.array([0.3, -6.0])  # unmodelled constant generalized force [N m, N]
    plant = make_plant(mu=(mu_true,) * 4, extra=tuple(offset))
    gamma = np.array([params.gamma_omega, params.gamma_v])
    M = np.array([GEO["I"], GEO["m"]])

    def command(t: float) -> np.ndarray:  # turning both ways: mu and d_omega are separable
        return np.array([0.6 if (t % 1.6) < 0.8 else -0.6, 0.4])

    log = run(layer, plant, command, 4.0, substeps=1)
    e, dhat = log["e"], log["dhat"]
    mu_hat = np.array(log["mu"])
    w = (
        0.5 * np.sum(M * e * e, axis=1)
        + 0.5 * np.sum((dhat - offset) ** 2 / gamma, axis=1)
        + 0.5 * (mu_hat - mu_true) ** 2 / params.gamma_mu
    )
    dw = np.diff(w)
    # decrease at every sample away from e = 0 (there the one-step lag of the sampled
    # adaptation is all there is) and away from the friction's sign change at omega = 0 (where
    # |omega x_i| < v_eps the held torque cannot follow the steep Coulomb law within a step)
    active = np.any(np.abs(e) > 0.1 * np.array([params.eps_omega, params.eps_v]), axis=1)
    active &= np.abs(log["eta"][:, 0]) * min(GEO["a"], GEO["b"]) > params.v_eps
    active = active[:-1]
    assert active.sum() > 500
    assert np.all(dw[active] < 0.0)
    assert w[-1] < 0.05 * w[0]
    assert mu_hat[-1] == pytest.approx(mu_true, abs=0.02)
    np.testing.assert_allclose(dhat[-1], offset, rtol=0.1)
    assert np.all(np.abs(dhat) <= np.array([params.d_max_omega, params.d_max_v]))
    assert np.all((mu_hat >= params.mu_min) & (mu_hat <= params.mu_max))


# --- tracking ------------------------------------------------------------------------------


@pytest.mark.parametrize("command", [smooth_command, step_command], ids=["smooth", "steps"])
def test_tracking_error_stays_within_derived_bound_under_friction_mismatch(command):
    params = dataclasses.replace(BacksteppingParams(), **NO_ADAPTATION)
    layer = make_layer(params)
    plant = make_plant(mu=(0.55, 0.85, 0.8, 0.6), f_roll=(0.02,) * 4)
    log = run(layer, plant, command, 2.0)
    M = np.array([GEO["I"], GEO["m"]])
    q_nom = np.array([layer.nominal_resistance(x) for x in log["eta"]])
    # the disturbance the law meets in step k: the plant's mean resistance over the step (from
    # M (eta_k+1 - eta_k) / dt = u_k + Q_mean) minus the nominal model at the sample
    q_mean = M * np.diff(log["eta"][:, :2], axis=0) / DT - log["u"][:-1]
    delta = np.max(np.abs(q_mean - q_nom[:-1]), axis=0)
    bound = layer.ultimate_bound(delta)
    err = np.max(np.abs(log["e"]), axis=0)
    assert np.all(err <= bound * (1 + 1e-9)), (err, bound)
    assert np.all(err > 0.3 * bound)  # the bound is not vacuous
    assert not np.any(log["sat"])


def test_steady_error_equals_predicted_equilibrium_and_adaptation_removes_it():
    off = dataclasses.replace(BacksteppingParams(), **NO_ADAPTATION)
    mismatch = {"mu": (0.55, 0.85, 0.8, 0.6), "f_roll": (0.02,) * 4}
    cmd = np.array([0.7, 0.3])
    layer = make_layer(off)
    plant = make_plant(**mismatch)
    log = run(layer, plant, lambda t: cmd, 1.0)
    eta_end = log["eta"][-1]
    d = plant.generalized_resistance(eta_end) - layer.nominal_resistance(eta_end)
    predicted = np.sign(d) * layer.ultimate_bound(np.abs(d))
    np.testing.assert_allclose(log["e"][-1], predicted, rtol=0.01, atol=1e-6)
    assert abs(predicted[0]) > 0.01  # a visible offset without adaptation
    layer = make_layer(BacksteppingParams())
    log = run(layer, make_plant(**mismatch), lambda t: cmd, 2.5, substeps=1)
    assert np.all(np.abs(log["eta"][-1][:2] - cmd) < 0.05 * np.abs(predicted) + 1e-5)


# --- saturation and wind-up ----------------------------------------------------------------


def test_saturate_sides_box_and_yaw_priority():
    rng = np.random.default_rng(5)
    tmax = 2.0
    for _ in range(2000):
        tl, tr = rng.uniform(-6, 6, 2)
        ol, orr, sat = saturate_sides(tl, tr, tmax)
        assert abs(ol) <= tmax + 1e-12 and abs(orr) <= tmax + 1e-12
        assert sat == (max(abs(tl), abs(tr)) > tmax)
        if not sat:
            assert (ol, orr) == (tl, tr)
        elif abs(tr - tl) <= 2 * tmax:
            assert orr - ol == pytest.approx(tr - tl)  # the turning torque is kept


def test_saturation_bounds_flag_and_no_windup_overshoot():
    tmax = 1.0  # a weak robot: 1 N m per side
    cmd = lambda t: np.array([0.0, 1.0])  # noqa: E731
    extra = (0.0, -3.0)  # unmodelled drag [N]

    def overshoot(anti_windup: bool):
        p = dataclasses.replace(BacksteppingParams(), anti_windup=anti_windup)
        layer = make_layer(p, tau_side_max=tmax)
        log = run(layer, make_plant(mu=(p.mu_nom,) * 4, extra=extra), cmd, 2.0, substeps=1)
        tau, req, sat = log["tau"], log["req"], log["sat"]
        assert np.all(np.abs(tau) <= tmax + 1e-12)
        np.testing.assert_array_equal(sat, np.max(np.abs(req), axis=1) > tmax)
        np.testing.assert_array_equal(tau[~sat], req[~sat])
        assert sat[:300].mean() > 0.9  # a long saturation at the start
        last_sat = np.nonzero(sat)[0][-1]
        return np.max(log["eta"][:, 1]) - 1.0, log, last_sat, layer

    ov, log, last_sat, layer = overshoot(True)
    ov_wind, _, _, _ = overshoot(False)
    # after the saturation the error obeys the unsaturated law with disturbance d - d_hat
    resid = np.max(np.abs(extra[1] - log["dhat"][last_sat:, 1]))
    bound = layer.ultimate_bound(np.array([0.0, resid]))[1]
    assert ov <= bound + 1e-3, (ov, bound)
    assert ov_wind > 3.0 * max(ov, 1e-3), (ov, ov_wind)
    assert np.all(np.diff(log["dhat"][: last_sat + 1], axis=0)[log["sat"][:last_sat]] == 0.0)


# --- determinism, construction, bad input --------------------------------------------------


def test_same_inputs_give_bit_identical_results():
    runs = [run(make_layer(BacksteppingParams()), make_plant(), step_command, 0.3) for _ in "ab"]
    for key in ("tau", "eta", "dhat"):
        assert np.array_equal(runs[0][key], runs[1][key])


def test_from_geometry_reads_attributes():
    geo = SimpleNamespace(tau_max=4.0, **GEO)
    layer = BacksteppingTorque.from_geometry(BacksteppingParams(), geo)
    assert layer.tau_side_max == 8.0 and layer.I == GEO["I"]
    with pytest.raises(ControllerError, match="tau_max"):
        BacksteppingTorque.from_geometry(BacksteppingParams(), SimpleNamespace(**GEO))


@pytest.mark.parametrize(
    "field", [f.name for f in dataclasses.fields(BacksteppingParams) if f.name != "anti_windup"]
)
@pytest.mark.parametrize("value", [float("nan"), -1.0, float("inf"), "fast", None])
def test_bad_params_name_the_field(field, value):
    with pytest.raises(ControllerError, match=field):
        BacksteppingParams(**{field: value})


@pytest.mark.parametrize("field", ["k_omega", "k_v", "filter_bandwidth", "eps_v", "v_eps"])
def test_zero_is_refused_where_a_positive_value_is_needed(field):
    with pytest.raises(ControllerError, match=field):
        BacksteppingParams(**{field: 0.0})


@pytest.mark.parametrize("name", ["m", "I", "c", "r", "tau_side_max", "a", "b", "g"])
@pytest.mark.parametrize("value", [0.0, float("nan")])
def test_bad_constructor_values_name_the_argument(name, value):
    kw = {**GEO, "tau_side_max": 8.0, name: value}
    with pytest.raises(ControllerError, match=rf"\b{name}\b"):
        BacksteppingTorque(
            BacksteppingParams(),
            kw["m"],
            kw["I"],
            kw["c"],
            kw["r"],
            kw["tau_side_max"],
            a=kw["a"],
            b=kw["b"],
            g=kw["g"],
        )


def test_missing_geometry_for_nominal_model_is_refused():
    with pytest.raises(ControllerError, match="a, b, g"):
        BacksteppingTorque(BacksteppingParams(), 14.0, 0.1, 0.125, 0.0625, 8.0)
    p = dataclasses.replace(BacksteppingParams(), mu_nom=0.0, gamma_mu=0.0)
    BacksteppingTorque(p, 14.0, 0.1, 0.125, 0.0625, 8.0)  # no Coulomb model: no geometry needed
    with pytest.raises(ControllerError, match="a, b, g"):  # rolling resistance needs the loads
        BacksteppingTorque(dataclasses.replace(p, f_roll_nom=0.01), 14.0, 0.1, 0.125, 0.0625, 8.0)


@pytest.mark.parametrize(
    ("kw", "name"), [({"mu_nom": 2.0}, "mu_nom"), ({"mu_min": 0.8, "mu_max": 0.5}, "mu_min")]
)
def test_friction_box_is_checked(kw, name):
    with pytest.raises(ControllerError, match=name):
        BacksteppingParams(**kw)


@pytest.mark.parametrize(
    ("kw", "name"),
    [
        ({"eta": [np.nan, 0, 0]}, "eta"),
        ({"eta": [0, 0]}, "eta"),
        ({"eta_d": [0, 0, 0]}, "eta_d"),
        ({"eta_d": [0, np.inf]}, "eta_d"),
        ({"dt": 0.0}, "dt"),
        ({"dt": np.nan}, "dt"),
        ({"cross": [np.nan, 0.0]}, "cross"),
    ],
)
def test_bad_call_arguments_name_the_argument(kw, name):
    layer = make_layer(BacksteppingParams())
    args = {"eta": np.zeros(3), "eta_d": np.zeros(2), "dt": DT, "cross": None, **kw}
    with pytest.raises(ControllerError, match=rf"^{name}\b"):
        layer.torques(**args)


# --- the float implementation against the array formulation ---------------------------------


class _ArrayLaw:
    """The law written with numpy arrays, as derived (module docstring); the reference that the
    per-step float implementation must reproduce bit for bit."""

    def __init__(self, p: BacksteppingParams, tau_side_max: float) -> None:
        g = GEO
        self.p, self.tsm = p, tau_side_max
        self.M = np.array([g["I"], g["m"]])
        self.K = np.array([p.k_omega, p.k_v])
        self.kr = np.array([p.k_r_omega, p.k_r_v])
        self.eps = np.array([p.eps_omega, p.eps_v])
        self.gamma = np.array([p.gamma_omega, p.gamma_v])
        self.dmax = np.array([p.d_max_omega, p.d_max_v])
        self.x = np.array([g["a"], -g["b"], -g["b"], g["a"]])
        self.y = np.array([g["c"], g["c"], -g["c"], -g["c"]])
        gamma = np.array([g["b"], g["a"], g["a"], g["b"]]) / (g["a"] + g["b"])
        self.n = gamma * g["m"] * g["g"] / 2.0  # static loads N_i = gamma_i m g / 2
        self.f = np.full(4, p.f_roll_nom)
        self.ref = self.ref_dot = None
        self.d_hat, self.mu_hat = np.zeros(2), p.mu_nom

    def wrench(self, eta, mu, f):
        v_xi, v_yi = eta[1] - eta[0] * self.y, eta[2] + eta[0] * self.x
        f_x = -f * self.n * np.tanh(v_xi / self.p.v_eps)
        f_y = -mu * self.n * np.tanh(v_yi / self.p.v_eps)
        return float(np.sum(self.x * f_y - self.y * f_x)), float(np.sum(f_x))

    def torques(self, eta, eta_d, dt, cross):
        p, w = self.p, self.p.filter_bandwidth
        if self.ref is None:
            self.ref, self.ref_dot = eta[:2].copy(), np.zeros(2)
        ref, ref_dot = self.ref, self.ref_dot
        ex, dx = np.exp(-w * dt), ref - eta_d
        self.ref = eta_d + ex * ((1.0 + w * dt) * dx + dt * ref_dot)
        self.ref_dot = ex * (-(w * w) * dt * dx + (1.0 - w * dt) * ref_dot)
        e = eta[:2] - ref
        m_r, f_rx = self.wrench(eta, np.full(4, self.mu_hat), self.f)
        q_nom = np.array([m_r, f_rx + GEO["m"] * eta[2] * eta[0]])
        u = (
            self.M * ((self.ref - ref) / dt - self.K * e)
            - q_nom
            - self.d_hat
            - cross
            - self.kr * np.tanh(e / self.eps)
        )
        diff, total = GEO["r"] * u[0] / GEO["c"], GEO["r"] * u[1]
        req = (0.5 * (total - diff), 0.5 * (total + diff))
        tl, tr, sat = saturate_sides(*req, self.tsm)
        out = (tl, tr, sat, *req, *ref, *ref_dot, *e, *self.d_hat, self.mu_hat)
        if not (sat and p.anti_windup):
            self.d_hat = np.clip(self.d_hat + dt * self.gamma * e, -self.dmax, self.dmax)
            if p.gamma_mu > 0.0:
                y, _ = self.wrench(eta, np.ones(4), np.zeros(4))
                mu_new = self.mu_hat + dt * p.gamma_mu * y * e[0]
                self.mu_hat = min(max(mu_new, p.mu_min), p.mu_max)
        return out


@pytest.mark.parametrize(
    ("kw", "tsm"),  # tsm [N m]: low enough to saturate on the step command's reversals
    [
        ({}, 2.5),
        ({"gamma_mu": 2.0, "f_roll_nom": 0.03, "mu_min": 0.2}, 2.5),  # mu_hat adapts
        ({"anti_windup": False}, 2.5),
        ({"mu_nom": 0.0, "gamma_mu": 0.0, "f_roll_nom": 0.0}, 1.2),  # no Coulomb model
    ],
)
def test_float_law_and_unchecked_path_equal_the_array_formulation_bit_for_bit(kw, tsm):
    params = dataclasses.replace(BacksteppingParams(), **kw)
    ref = _ArrayLaw(params, tsm)
    checked, unchecked = make_layer(params, tsm), make_layer(params, tsm)
    plant = make_plant(mu=(0.5, 0.9, 0.7, 0.6), f_roll=(0.02, 0.03, 0.01, 0.04))
    rng = np.random.default_rng(5)
    eta = np.array([0.1, 0.05, 0.0])
    saturated = mu_moved = 0
    for k in range(1500):
        eta_d = step_command(k * DT) + 0.3 * np.sin(0.01 * k)
        cross = rng.uniform(-0.5, 0.5, 2)
        want = ref.torques(eta, eta_d, DT, cross)
        out = checked.torques(eta, eta_d, DT, cross)
        got = (
            out.tau_L,
            out.tau_R,
            out.saturated,
            out.tau_L_request,
            out.tau_R_request,
            *out.eta_ref,
            *out.eta_ref_dot,
            *out.error,
            *out.estimate,
            out.mu_hat,
        )
        fast = unchecked.torques_unchecked(*eta.tolist(), *eta_d.tolist(), DT, *cross.tolist())
        assert got == want, k  # exact equality, every field
        assert fast == want[:3], k
        saturated += want[2]
        mu_moved += want[-1] != params.mu_nom
        eta = plant.step(eta, want[0], want[1], DT)
    assert 0 < saturated < 1500  # both branches (saturated: adaptation frozen) were exercised
    assert mu_moved > 0 or params.gamma_mu == 0.0
    assert np.array_equal(checked.d_hat, ref.d_hat) and np.array_equal(unchecked.d_hat, ref.d_hat)
    assert np.array_equal(unchecked.filter.x, ref.ref)
    assert np.array_equal(checked.filter.xd, ref.ref_dot)
