"""The backstepping torque layer on the reduced model (11)-(12): Lyapunov decrease, bounds, filter,
for one robot and for batches of robots with different gains.

Robot numbers here are test data for the plain-numpy model (the testbed reads them from the MJCF).
The layer was tuned on this model with k = 10 1/s and a 25 rad/s filter (``REDUCED_MODEL_GAINS``);
the class defaults are the MuJoCo plant's gains, so these tests pass the reduced-model ones. The
identities below are exact with the nominal model at the measured state
(``coulomb_at_reference = false``), which ``reduced`` sets; the default evaluates its Coulomb
terms at the filtered command, which adds e^T (Q(eta) - Q(eta_f)) <= 0 to the decrease
(checked as an inequality, ``test_..._at_the_command_decreases_at_least_as_fast``).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from types import SimpleNamespace

import numpy as np
import pytest

from ssmr_mj.controllers.backstepping import (
    REDUCED_MODEL_GAINS,
    ROW,
    BacksteppingBatch,
    BacksteppingParams,
    BacksteppingTorque,
    saturate_sides,
)
from ssmr_mj.controllers.errors import ControllerError
from ssmr_mj.controllers.laws import DIAG, N_DIAG, TorqueLayerBatch
from ssmr_mj.errors import InputError
from ssmr_mj.ideal import ReducedDynamics, ReducedParams
from ssmr_mj.paths import scenarios_dir

GEO = {"a": 0.09, "b": 0.06, "c": 0.125, "r": 0.0625, "m": 14.0, "I": 0.12, "g": 9.81}
M2 = np.array([GEO["I"], GEO["m"]])
DT = 1e-3  # physics step [s]
CONTROL_DT = 0.01  # kinematic update period [s] (zero-order hold)
NO_ADAPTATION = {"gamma_omega": 0.0, "gamma_v": 0.0, "gamma_mu": 0.0}


def reduced(**kw) -> BacksteppingParams:
    """The gains tuned on the reduced model, the nominal model at the measured state (where the
    identities are exact), with changes."""
    base = {**REDUCED_MODEL_GAINS, "coulomb_at_reference": False}
    return dataclasses.replace(BacksteppingParams(), **{**base, **kw})


def make_layer(params: BacksteppingParams, tau_side_max: float = 1000.0) -> BacksteppingTorque:
    g = GEO
    return BacksteppingTorque(
        params, g["m"], g["I"], g["c"], g["r"], tau_side_max, a=g["a"], b=g["b"], g=g["g"]
    )


def make_batch(params: list[BacksteppingParams], tau_side_max: float = 1000.0):
    g = GEO
    return BacksteppingBatch(
        params, g["m"], g["I"], g["c"], g["r"], tau_side_max, g["a"], g["b"], g["g"]
    )


def make_plant(**kw) -> ReducedDynamics:
    return ReducedDynamics(ReducedParams(**GEO, **kw))


def run(params, plants, commands, duration, eta0=None, cross=None, substeps=2, tsm=1000.0,
        eta_ref=None):  # fmt: skip
    """Close N loops at once: a BacksteppingBatch of len(params) robots (its bound step, one
    kernel call per physics step), robot i on its own reduced plant with commands[i](t) sampled
    every CONTROL_DT and held. Returns one dict of arrays per robot."""
    n = len(params)
    layer = make_batch(list(params), tsm)
    if eta_ref is not None:
        layer.reset(eta_ref=np.asarray(eta_ref, dtype=float))
    eta = np.zeros((n, 3)) if eta0 is None else np.array(eta0, dtype=float).reshape(n, 3)
    cmd, crs, tau = np.zeros((n, 2)), np.zeros((n, 2)), np.zeros((n, 2))
    sat, active = np.zeros(n, dtype=bool), np.ones(n, dtype=bool)
    step = layer.bind(eta, None, cmd, crs, DT, active, tau, sat)
    keys = ("t", "eta", "e", "ref", "tau", "req", "sat", "dhat", "mu", "Q", "Qnom", "u")
    logs = [{k: [] for k in keys} for _ in range(n)]
    for k in range(round(duration / DT)):
        t = k * DT
        if k % round(CONTROL_DT / DT) == 0:
            cmd[:] = [c(t) for c in commands]
        if cross is not None:
            crs[:] = cross(k, eta)
        qnom = layer.nominal(eta, layer.mu_hat.copy())
        step()
        d = layer.diag
        for i, log in enumerate(logs):
            log["t"].append(t)
            log["eta"].append(eta[i].copy())
            log["e"].append(d[i, DIAG["error"]].copy())
            log["ref"].append(d[i, DIAG["eta_ref"]].copy())
            log["tau"].append(tau[i].copy())
            log["req"].append(d[i, [DIAG["tau_L_request"], DIAG["tau_R_request"]]])
            log["sat"].append(bool(sat[i]))
            log["dhat"].append(d[i, DIAG["estimate"]].copy())
            log["mu"].append(d[i, DIAG["mu_hat"]])
            log["Q"].append(plants[i].generalized_resistance(eta[i]))
            log["Qnom"].append(qnom[i, :2])
            log["u"].append(
                np.array(
                    [
                        GEO["c"] * (tau[i, 1] - tau[i, 0]) / GEO["r"],
                        (tau[i, 0] + tau[i, 1]) / GEO["r"],
                    ]
                )
            )
        for i in range(n):
            eta[i] = plants[i].step(eta[i], tau[i, 0], tau[i, 1], DT, substeps=substeps)
    return [{k: np.array(v) for k, v in log.items()} for log in logs]


def smooth_command(t: float) -> np.ndarray:
    return np.array([0.8 * math.sin(1.3 * t) + 0.3, 0.4 + 0.2 * math.sin(0.9 * t)])


def step_command(t: float) -> np.ndarray:
    return np.array([0.6 if t < 0.6 else -0.5, 0.3 if t < 0.9 else 0.6])


def shifted(command, scale: float, offset: tuple[float, float]):
    return lambda t: scale * command(t) + np.asarray(offset)


#: Three robots of one batch: different gains, robust terms and boundary layers.
VARIANTS = (
    {},
    {"k_omega": 16.0, "k_v": 7.0, "k_r_omega": 0.3, "eps_v": 0.08, "filter_bandwidth": 40.0},
    {"k_omega": 6.0, "k_v": 14.0, "k_r_v": 5.0, "eps_omega": 0.3, "filter_bandwidth": 18.0},
)


# --- the command filter --------------------------------------------------------------------


@pytest.mark.parametrize("n", [1, 3])
def test_filter_is_the_exact_transition_for_a_held_command(n):
    """x'' = w^2 (u - x) - 2 w x' from rest under a held u: the tracked eta_ref and its rate are
    the closed-form step response u (1 - (1 + w t) e^-wt) and its derivative u w^2 t e^-wt."""
    w = np.array([25.0, 80.0, 150.0])[:n]
    layer = make_batch([reduced(filter_bandwidth=float(x)) for x in w])
    layer.reset(eta_ref=np.zeros((n, 2)))
    u = np.array([[1.5, -0.7], [-0.4, 0.9], [2.0, 0.1]])[:n]
    eta, tau = np.zeros((n, 3)), np.zeros((n, 2))
    ref, ref_dot = [], []
    for _ in range(300):
        layer.step(eta, None, u, np.zeros((n, 2)), DT, np.ones(n, bool), tau, np.zeros(n, bool))
        ref.append(layer.diag[:, DIAG["eta_ref"]].copy())
        ref_dot.append(layer.diag[:, DIAG["eta_ref_dot"]].copy())
    t = np.arange(300)[:, None, None] * DT
    wt = w[None, :, None] * t
    x_exact = u * (1.0 - (1.0 + wt) * np.exp(-wt))
    xd_exact = u * (w[None, :, None] ** 2 * t * np.exp(-wt))
    np.testing.assert_allclose(np.array(ref), x_exact, atol=1e-12)
    np.testing.assert_allclose(np.array(ref_dot), xd_exact, atol=1e-12 * w.max() ** 2)
    assert np.all(np.abs(np.array(ref)[-1]) > 0.9 * np.abs(u))  # every filter moved


@pytest.mark.parametrize("n", [1, 3])
def test_filter_derivative_vs_finite_differences_under_held_steps(n):
    """Over each step the input is held and x is smooth inside it: the increment equals the
    trapezoid of x' up to dt^3 w^3 |u| / 12."""
    w = np.array([25.0, 60.0, 150.0])[:n]
    layer = make_batch([reduced(filter_bandwidth=float(x)) for x in w])
    layer.reset(eta_ref=np.zeros((n, 2)))
    rng = np.random.default_rng(3)
    eta, tau, u = np.zeros((n, 3)), np.zeros((n, 2)), np.zeros((n, 2))
    step = layer.bind(eta, None, u, np.zeros((n, 2)), DT, np.ones(n, bool), tau, np.zeros(n, bool))
    xs, xds = [], []
    for k in range(600):
        if k % 10 == 0:
            u[:] = rng.uniform(-1.0, 1.0, (n, 2))
        step()
        xs.append(layer.diag[:, DIAG["eta_ref"]].copy())
        xds.append(layer.diag[:, DIAG["eta_ref_dot"]].copy())
    x, xd = np.array(xs), np.array(xds)
    inc = x[1:] - x[:-1]
    trap = 0.5 * DT * (xd[1:] + xd[:-1])
    bound = DT**3 * w[None, :, None] ** 3 * 2.0 / 12.0 * 4
    assert np.all(np.abs(inc - trap) < bound)
    assert np.all(np.max(np.abs(inc), axis=(0, 2)) > 1e-4)  # every filter moved


# --- the nominal resistance ----------------------------------------------------------------


def test_nominal_moment_inside_wheelbase_is_the_derived_closed_form():
    mus = (0.7, 0.45, 1.1)
    layer = make_batch([reduced(v_eps=1e-7, mu_nom=mu) for mu in mus])
    single = make_layer(reduced(v_eps=1e-7))
    a, b, m, g = GEO["a"], GEO["b"], GEO["m"], GEO["g"]
    rng = np.random.default_rng(0)
    for _ in range(50):
        omega = rng.choice([-1, 1], 3) * rng.uniform(0.2, 2.0, 3)
        p_ix = rng.uniform(-b * 0.95, a * 0.95, 3)  # ICR between the axles x = -b, +a
        eta = np.c_[omega, rng.uniform(-1, 1, 3), -p_ix * omega]
        q = layer.nominal(eta)
        expected = -np.array(mus) * (2 * a * b / (a + b)) * m * g * np.sign(omega)
        np.testing.assert_allclose(q[:, 0], expected, rtol=1e-9)
        np.testing.assert_allclose(q[:, 1], m * eta[:, 2] * eta[:, 0], rtol=1e-9)
        # the regressor is dM_r/dmu, and the single-robot API reads the same model
        np.testing.assert_allclose(q[:, 2], expected / np.array(mus), rtol=1e-9)
        assert single.nominal_resistance(eta[0]) == pytest.approx(q[0, :2], rel=1e-15)
        assert single.friction_regressor(eta[0]) == pytest.approx(q[0, 2], rel=1e-15)


def test_nominal_model_is_the_plants_coulomb_model_at_uniform_friction():
    """The layer's Q_nom (the Coriolis term added, one mu passed as four) against the reduced
    plant's Q (the same kernel, coulomb_terms, at four equal mu_i)."""
    rng = np.random.default_rng(8)
    for mu, f in ((0.7, 0.0), (0.5, 0.03)):
        layer = make_layer(reduced(mu_nom=mu, f_roll_nom=f))
        plant = make_plant(mu=(mu,) * 4, f_roll=(f,) * 4)
        for _ in range(50):
            eta = rng.uniform(-1, 1, 3)
            np.testing.assert_allclose(
                layer.nominal_resistance(eta), plant.generalized_resistance(eta), atol=1e-12
            )


def test_the_named_row_is_the_packed_columns():
    """The kernel's record (ROW) and the float views state, prm, diag are one memory: each gain
    and the geometry land in their named fields, and a step's diagnostics in DIAG's columns."""
    p = reduced(k_omega=3.0, k_v=4.0, k_r_omega=0.5, k_r_v=2.0, mu_nom=0.6)
    batch = make_batch([p, reduced(k_v=7.0)])
    rows = batch._rows
    assert rows.dtype == ROW and rows.shape == (2,)
    assert ROW.itemsize == 8 * (batch.state.shape[1] + batch.prm.shape[1] + N_DIAG)
    assert tuple(rows["k"][0]) == (3.0, 4.0) and tuple(rows["k_r"][0]) == (0.5, 2.0)
    assert rows["k"][1, 1] == 7.0 and rows["mass"][1] == GEO["m"] and rows["inertia"][0] == GEO["I"]
    assert tuple(rows["x"][0]) == (GEO["a"], -GEO["b"], -GEO["b"], GEO["a"])
    assert rows["normal"][0].sum() == pytest.approx(GEO["m"] * GEO["g"])
    assert rows["mu_hat"][0] == 0.6 == batch.mu_hat[0]  # reset starts the estimate at mu_nom
    eta, cmd = np.array([[0.2, 0.5, 0.01]] * 2), np.array([[0.3, 0.4]] * 2)
    tau, sat = np.zeros((2, 2)), np.zeros(2, dtype=bool)
    batch.step(eta, None, cmd, np.zeros((2, 2)), DT, np.ones(2, dtype=bool), tau, sat)
    assert np.array_equal(rows["diag"], batch.diag)
    assert np.array_equal(rows["ref"], batch.eta_ref)  # the filter, advanced by the step
    # the step tracked the filter's start, the first measured (omega, v_x): zero error
    assert np.array_equal(batch.diag[:, DIAG["eta_ref"]], eta[:, :2])
    assert np.array_equal(batch.diag[:, DIAG["error"]], np.zeros((2, 2)))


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
    with pytest.raises(InputError, match="mu"):
        ReducedParams(**GEO, mu=(0.5, 0.0, 0.5, 0.5))
    with pytest.raises(InputError, match="f_roll"):
        ReducedParams(**GEO, f_roll=(0.0, 0.0, -0.1, 0.0))
    with pytest.raises(InputError, match="v_eps"):
        ReducedParams(**GEO, v_eps=0.0)


# --- Lyapunov decrease ---------------------------------------------------------------------


def _channels(p: BacksteppingParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return (
        np.array([p.k_omega, p.k_v]),
        np.array([p.k_r_omega, p.k_r_v]),
        np.array([p.eps_omega, p.eps_v]),
    )


def _energy_steps(n: int, at_reference: bool) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Robots 0..n-1 without adaptation on their exact nominal model, started far from their
    filters: per robot, the steps of W = 1/2 e^T M e outside the boundary layer's, the measured
    variant's identity for them (dW/dt = -e^T M K e - e^T k_r tanh(e / eps), trapezoid along the
    run) and which steps are large enough to compare. Checks W falls at every step outside."""
    params = [
        reduced(**NO_ADAPTATION, **v, coulomb_at_reference=at_reference) for v in VARIANTS[:n]
    ]
    plants = [make_plant(mu=(p.mu_nom,) * 4) for p in params]  # nominal model exact
    commands = [
        step_command,
        shifted(step_command, 0.7, (0.2, -0.1)),
        shifted(step_command, -1.0, (0.0, 0.8)),
    ]
    eta0 = [[1.2, -0.6, 0.0], [-0.8, 0.9, 0.0], [0.5, 1.5, 0.0]][:n]  # far from the filters
    logs = run(params, plants, commands[:n], 1.0, eta0=eta0, substeps=1, eta_ref=np.zeros((n, 2)))
    steps = []
    for p, log in zip(params, logs, strict=True):
        kk, kr, eps = _channels(p)
        e = log["e"]
        w = 0.5 * np.sum(M2 * e * e, axis=1)
        outside = np.any(np.abs(e) > eps, axis=1)[:-1]
        assert outside.sum() > 50
        dw = np.diff(w)
        assert np.all(dw[outside] < 0.0)
        wdot = -np.sum(M2 * kk * e * e, axis=1) - np.sum(e * kr * np.tanh(e / eps), axis=1)
        pred = 0.5 * DT * (wdot[1:] + wdot[:-1])
        big = outside & (np.abs(pred) > 1e-3 * np.max(np.abs(pred)))
        assert not np.any(log["sat"])
        steps.append((dw, pred, big))
    return steps


@pytest.mark.parametrize("n", [1, 3])
def test_error_energy_decreases_outside_boundary_layer_with_exact_nominal_model(n):
    for dw, pred, big in _energy_steps(n, at_reference=False):
        np.testing.assert_allclose(dw[big], pred[big], rtol=0.05)  # the derivation


@pytest.mark.parametrize("n", [1, 3])
def test_error_energy_with_the_model_at_the_command_decreases_at_least_as_fast(n):
    """The default layer (Coulomb terms at the filtered command): dW/dt = -e^T M K e
    - e^T k_r tanh(e / eps) + e^T (Q(eta) - Q(eta_f)), the last term <= 0 because Coulomb
    friction is monotone; so W falls outside the boundary layer at least as fast as the
    measured variant's identity says (to the 5 % of its discrete check), and strictly faster
    somewhere in the batch (else the term would be vacuous here)."""
    faster: list[bool] = []
    for dw, pred, big in _energy_steps(n, at_reference=True):
        assert np.all(dw[big] <= pred[big] + 0.05 * np.abs(pred[big]))
        faster.append(bool(np.any(dw[big] < pred[big] - 0.05 * np.abs(pred[big]))))
    assert any(faster), faster  # the extra term is not vacuous here (robot 0's step command)


@pytest.mark.parametrize("n", [1, 3])
def test_cross_term_makes_the_composite_lyapunov_function_decrease(n):
    """Artificial kinematic layer z-dot = -Kz z + G e, V = 1/2 z^T z, cross = G^T z, per robot.

    Derived: d/dt (V + 1/2 e^T M e) = -z^T Kz z - e^T M K e - e^T k_r tanh(e / eps).
    """
    params = [reduced(**NO_ADAPTATION, **v) for v in VARIANTS[:n]]
    kz = np.array([2.0, 1.5, 3.0])
    gm = 8.0 * np.array([[2.0, 0.0], [0.0, 3.0], [1.0, -1.5]])
    cmd = np.array([[0.4, 0.2], [-0.3, 0.5], [0.6, -0.1]])[:n]
    z0 = np.array([[-1.0, 1.0, -0.5], [-1.2, 1.1, -0.6], [-0.6, 0.7, -1.1]])[:n]

    def closed_loop(with_cross: bool, dt: float):
        layer = make_batch(params)
        plants = [make_plant(mu=(p.mu_nom,) * 4) for p in params]
        layer.reset(eta_ref=cmd)
        z = z0.copy()  # chosen so that z^T G e > 0 at the start
        eta = np.array([[0.0, 0.2, 0.0], [-0.7, 0.5, 0.0], [0.3, 0.0, 0.0]])[:n]
        tau, sat, crs = np.zeros((n, 2)), np.zeros(n, bool), np.zeros((n, 2))
        step = layer.bind(eta, None, cmd, crs, dt, np.ones(n, bool), tau, sat)
        ws, wdots = [], []
        for _ in range(round(0.5 / dt)):
            e = eta[:, :2] - layer.eta_ref
            crs[:] = z @ gm if with_cross else 0.0
            step()
            assert np.array_equal(layer.diag[:, DIAG["error"]], e)
            wdot = -np.sum(kz * z * z, axis=1)
            for i, p in enumerate(params):
                kk, kr, eps = _channels(p)
                wdot[i] -= np.sum(M2 * kk * e[i] ** 2) + np.sum(e[i] * kr * np.tanh(e[i] / eps))
            ws.append(0.5 * np.sum(z * z, axis=1) + 0.5 * np.sum(M2 * e * e, axis=1))
            wdots.append(wdot)
            for i in range(n):
                eta[i] = plants[i].step(eta[i], tau[i, 0], tau[i, 1], dt, substeps=1)
            e_next = eta[:, :2] - layer.eta_ref
            # z by the trapezoid rule, implicit in z
            z = (z + 0.5 * dt * (-kz * z + e @ gm.T + e_next @ gm.T)) / (1.0 + 0.5 * dt * kz)
        w, wdot = np.array(ws), np.array(wdots)
        dw = np.diff(w, axis=0)
        pred = 0.5 * dt * (wdot[1:] + wdot[:-1])
        return dw, np.max(np.abs(dw - pred), axis=0) / np.max(np.abs(pred), axis=0)

    dw, resid = closed_loop(True, DT)
    assert np.all(dw < 0.0)
    assert np.all(resid < 0.15)
    # finite-difference check of the derivation: the residual is the sampling error, O(dt)
    _, resid_fine = closed_loop(True, DT / 4)
    assert np.all(resid_fine < 0.5 * resid)
    # without the cancellation the coupling makes W grow: the test can tell
    dw_nc, resid_nc = closed_loop(False, DT)
    assert np.all(np.any(dw_nc > 0.0, axis=0))
    assert np.all(resid_nc > 1.0)


@pytest.mark.parametrize("n", [1, 2])
def test_adaptive_lyapunov_function_decreases_and_estimates_converge(n):
    """Friction mu (mu_nom 0.7) and a constant offset d per robot: the regressor form is exact."""
    params = [reduced(), reduced(gamma_omega=4.0, gamma_v=300.0, gamma_mu=0.08)][:n]
    mu_true = (0.5, 0.9)[:n]
    offsets = np.array([[0.3, -6.0], [-0.2, 4.0]])[:n]  # unmodelled constant force [N m, N]
    plants = [
        make_plant(mu=(m,) * 4, extra=tuple(o)) for m, o in zip(mu_true, offsets, strict=True)
    ]

    def command(t: float) -> np.ndarray:  # turning both ways: mu and d_omega are separable
        return np.array([0.6 if (t % 1.6) < 0.8 else -0.6, 0.4])

    logs = run(params, plants, [command, shifted(command, 0.8, (0.1, 0.1))][:n], 4.0, substeps=1)
    for p, mu_t, off, log in zip(params, mu_true, offsets, logs, strict=True):
        gamma = np.array([p.gamma_omega, p.gamma_v])
        e, dhat, mu_hat = log["e"], log["dhat"], log["mu"]
        w = (
            0.5 * np.sum(M2 * e * e, axis=1)
            + 0.5 * np.sum((dhat - off) ** 2 / gamma, axis=1)
            + 0.5 * (mu_hat - mu_t) ** 2 / p.gamma_mu
        )
        dw = np.diff(w)
        # decrease at every sample away from e = 0 (there the one-step lag of the sampled
        # adaptation is all there is) and away from the friction's sign change at omega = 0
        # (where |omega x_i| < v_eps the held torque cannot follow the steep Coulomb law)
        active = np.any(np.abs(e) > 0.1 * np.array([p.eps_omega, p.eps_v]), axis=1)
        active &= np.abs(log["eta"][:, 0]) * min(GEO["a"], GEO["b"]) > p.v_eps
        active = active[:-1]
        assert active.sum() > 500
        assert np.all(dw[active] < 0.0)
        assert w[-1] < 0.05 * w[0]
        assert mu_hat[-1] == pytest.approx(mu_t, abs=0.02)
        np.testing.assert_allclose(dhat[-1], off, rtol=0.1)
        assert np.all(np.abs(dhat) <= np.array([p.d_max_omega, p.d_max_v]))
        assert np.all((mu_hat >= p.mu_min) & (mu_hat <= p.mu_max))


# --- tracking ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("command", "n"),
    [(smooth_command, 1), (step_command, 1), (step_command, 3)],
    ids=["smooth", "steps", "steps-batch"],
)
def test_tracking_error_stays_within_derived_bound_under_friction_mismatch(command, n):
    params = [reduced(**NO_ADAPTATION, **v) for v in VARIANTS[:n]]
    plants = [
        make_plant(mu=(0.55, 0.85, 0.8, 0.6), f_roll=(0.02,) * 4),
        make_plant(mu=(0.9, 0.6, 0.65, 0.95), f_roll=(0.01,) * 4),
        make_plant(mu=(0.5, 0.5, 0.75, 0.8), f_roll=(0.03,) * 4),
    ][:n]
    commands = [command, shifted(command, 0.8, (0.1, 0.05)), shifted(command, -0.6, (0.0, 0.3))]
    logs = run(params, plants, commands[:n], 2.0)
    bounds = make_batch(params)
    for i, log in enumerate(logs):
        # the disturbance the law meets in step k: the plant's mean resistance over the step
        # (from M (eta_k+1 - eta_k) / dt = u_k + Q_mean) minus the nominal model at the sample
        q_mean = M2 * np.diff(log["eta"][:, :2], axis=0) / DT - log["u"][:-1]
        delta = np.max(np.abs(q_mean - log["Qnom"][:-1]), axis=0)
        deltas = np.zeros((n, 2))
        deltas[i] = delta
        bound = bounds.ultimate_bound(deltas)[i]
        err = np.max(np.abs(log["e"]), axis=0)
        assert np.all(err <= bound * (1 + 1e-9)), (i, err, bound)
        assert np.all(err > 0.3 * bound)  # the bound is not vacuous
        assert not np.any(log["sat"])


def test_steady_error_equals_predicted_equilibrium_and_adaptation_removes_it():
    off = reduced(**NO_ADAPTATION)
    mismatch = {"mu": (0.55, 0.85, 0.8, 0.6), "f_roll": (0.02,) * 4}
    cmd = np.array([0.7, 0.3])
    layer = make_layer(off)
    plant = make_plant(**mismatch)
    (log,) = run([off], [plant], [lambda t: cmd], 1.0)
    eta_end = log["eta"][-1]
    d = plant.generalized_resistance(eta_end) - layer.nominal_resistance(eta_end)
    predicted = np.sign(d) * layer.ultimate_bound(np.abs(d))
    np.testing.assert_allclose(log["e"][-1], predicted, rtol=0.01, atol=1e-6)
    assert abs(predicted[0]) > 0.01  # a visible offset without adaptation
    (log,) = run([reduced()], [make_plant(**mismatch)], [lambda t: cmd], 2.5, substeps=1)
    assert np.all(np.abs(log["eta"][-1][:2] - cmd) < 0.05 * np.abs(predicted) + 1e-5)


def test_ultimate_bound_is_the_root_of_its_equation():
    """M k e* + k_r tanh(e*/eps) = delta per channel (brentq); 0 at delta = 0; linear if k_r = 0."""
    layer = make_layer(reduced())
    rng = np.random.default_rng(4)
    for delta in np.exp(rng.uniform(-8, 4, (200, 2))):
        e = layer.ultimate_bound(delta)
        for side, want in ((1.0 - 1e-12, -1.0), (1.0 + 1e-12, 1.0)):  # the root is bracketed
            x = e * side
            f = layer.M * layer.K * x + layer.k_r * np.tanh(x / layer.eps) - delta
            assert np.all(np.sign(f) == want), (delta, e)
        assert np.all(layer.ultimate_bound(delta * 1.01) > e)  # monotone
    assert layer.ultimate_bound(np.zeros(2)).tolist() == [0.0, 0.0]
    plain = make_layer(reduced(k_r_omega=0.0, k_r_v=0.0))
    np.testing.assert_allclose(plain.ultimate_bound(np.array([0.3, 2.0])), [0.3, 2.0] / (M2 * 10.0))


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
    """One batch: robot 0 with anti-windup, robot 1 without, on the same weak robot."""
    tmax = 1.0  # a weak robot: 1 N m per side
    extra = (0.0, -3.0)  # unmodelled drag [N]
    params = [reduced(anti_windup=True), reduced(anti_windup=False)]
    plants = [make_plant(mu=(p.mu_nom,) * 4, extra=extra) for p in params]
    cmd = [lambda t: np.array([0.0, 1.0])] * 2
    logs = run(params, plants, cmd, 2.0, substeps=1, tsm=tmax)
    ovs = []
    for log in logs:
        tau, req, sat = log["tau"], log["req"], log["sat"]
        assert np.all(np.abs(tau) <= tmax + 1e-12)
        np.testing.assert_array_equal(sat, np.max(np.abs(req), axis=1) > tmax)
        np.testing.assert_array_equal(tau[~sat], req[~sat])
        assert sat[:300].mean() > 0.9  # a long saturation at the start
        ovs.append(np.max(log["eta"][:, 1]) - 1.0)
    log = logs[0]
    last_sat = np.nonzero(log["sat"])[0][-1]
    # after the saturation the error obeys the unsaturated law with disturbance d - d_hat
    resid = np.max(np.abs(extra[1] - log["dhat"][last_sat:, 1]))
    bound = make_layer(params[0]).ultimate_bound(np.array([0.0, resid]))[1]
    assert ovs[0] <= bound + 1e-3, (ovs[0], bound)
    assert ovs[1] > 3.0 * max(ovs[0], 1e-3), ovs
    assert np.all(np.diff(log["dhat"][: last_sat + 1], axis=0)[log["sat"][:last_sat]] == 0.0)


# --- one robot alone and in a batch ---------------------------------------------------------

MIXED = (
    reduced(),
    reduced(gamma_mu=2.0, f_roll_nom=0.03, mu_min=0.2),
    reduced(anti_windup=False, k_omega=20.0),
    reduced(mu_nom=0.0, gamma_mu=0.0, f_roll_nom=0.0, filter_bandwidth=60.0),  # no Coulomb model
    BacksteppingParams(),  # the MuJoCo gains
)


def _closed_loop(params: list[BacksteppingParams], seeds: list[int], steps: int, tsm: float):
    """Robot i (params[i], its own command and cross term from seeds[i]) on its own reduced plant;
    every output per step: (steps, n, 14). n = 1 runs the single-robot API, n > 1 a batch."""
    n = len(params)
    plant = make_plant(mu=(0.5, 0.9, 0.7, 0.6), f_roll=(0.02, 0.03, 0.01, 0.04))
    rngs = [np.random.default_rng(s) for s in seeds]
    eta = np.tile([0.1, 0.05, 0.0], (n, 1))
    single = make_layer(params[0], tsm) if n == 1 else None
    batch = make_batch(params, tsm)
    cmd, crs, tau = np.zeros((n, 2)), np.zeros((n, 2)), np.zeros((n, 2))
    sat, active = np.zeros(n, bool), np.ones(n, bool)
    rows = np.empty((steps, n, 3 + N_DIAG))
    for k in range(steps):
        for i, s in enumerate(seeds):
            cmd[i] = step_command(k * DT) + 0.3 * np.sin(0.01 * k + s)
            crs[i] = rngs[i].uniform(-0.5, 0.5, 2)
        if single is not None:
            o = single.torques(eta[0], cmd[0], DT, crs[0])
            rows[k, 0] = [o.tau_L, o.tau_R, o.saturated, o.tau_L_request, o.tau_R_request,
                          *o.eta_ref, *o.eta_ref_dot, *o.error, *o.estimate, o.mu_hat]  # fmt: skip
            tau[0] = o.tau_L, o.tau_R
        else:
            batch.step(eta, None, cmd, crs, DT, active, tau, sat)
            rows[k] = np.c_[tau, sat, batch.diag]
        for i in range(n):
            eta[i] = plant.step(eta[i], tau[i, 0], tau[i, 1], DT, substeps=1)
    return rows


@pytest.fixture(scope="module")
def alone():
    """Each robot of MIXED alone (single-robot API) along its saturating, adapting closed loop."""
    return [_closed_loop([p], [1 + i], 1000, 2.5)[:, 0] for i, p in enumerate(MIXED)]


@pytest.mark.parametrize("order", [(0, 1, 2, 3, 4), (3, 4, 0, 2, 1), (4, 2, 1, 0, 3)])
def test_a_robot_has_the_same_bits_alone_and_at_any_position_of_a_mixed_batch(alone, order):
    """The torque limit (2.5 N m) saturates on the step command's reversals: both branches of
    the adaptation (frozen while saturated) run; every output is compared bit for bit."""
    rows = _closed_loop([MIXED[j] for j in order], [1 + j for j in order], 1000, 2.5)
    for pos, j in enumerate(order):
        want = alone[j]
        assert np.array_equal(rows[:, pos].view(np.int64), want.view(np.int64)), (pos, j)
        assert 0 < want[:, 2].sum() < len(want)


def test_inactive_robots_are_untouched_and_resume_where_they_stopped():
    params = list(MIXED[:3])
    batch, ref = make_batch(params, 2.5), make_batch(params, 2.5)
    rng = np.random.default_rng(0)
    eta, cmd, crs = (
        rng.normal(0, 0.3, (3, 3)),
        rng.normal(0, 0.5, (3, 2)),
        rng.normal(0, 0.2, (3, 2)),
    )
    tau, sat = np.full((3, 2), 7.0), np.zeros(3, bool)
    tau_r, sat_r = tau.copy(), sat.copy()
    active = np.array([True, False, True])
    for k in range(200):
        if k == 100:  # robot 1 joins later; its reference batch only runs from here
            active[1] = True
        frozen = (batch.state[1].copy(), batch.diag[1].copy(), tau[1].copy(), sat[1])
        batch.step(eta, None, cmd, crs, DT, active, tau, sat)
        ref.step(eta, None, cmd, crs, DT, np.array([True, k >= 100, True]), tau_r, sat_r)
        if not active[1]:
            assert np.array_equal(batch.state[1], frozen[0])
            assert np.array_equal(batch.diag[1], frozen[1], equal_nan=True)
            assert np.array_equal(tau[1], frozen[2]) and sat[1] == frozen[3]
        eta += 0.001 * rng.normal(0, 1, (3, 3))
    assert np.array_equal(batch.state, ref.state) and np.array_equal(tau, tau_r)
    # robot 1 started its filter at its first active step, as alone
    assert np.all(np.isfinite(batch.diag[1]))


def test_bound_step_is_one_call_on_the_live_arrays_and_checks_once():
    n = 2
    batch = make_batch([reduced(), reduced(k_v=20.0)])
    eta, cmd, crs = np.zeros((n, 3)), np.zeros((n, 2)), np.zeros((n, 2))
    tau, sat, active = np.zeros((n, 2)), np.zeros(n, bool), np.ones(n, bool)
    step = batch.bind(eta, None, cmd, crs, DT, active, tau, sat)
    cmd[:] = [[0.5, 0.2], [-0.3, 0.4]]  # written after binding: the step sees it
    for _ in range(50):
        step()
    assert np.all(batch.eta_ref != 0.0) and np.all(tau != 0.0)
    for bad, name in (
        ({"eta": np.zeros((3, 3))}, "eta"),
        ({"cmd": np.zeros((n, 2), dtype=np.float32)}, "cmd"),
        ({"cross": np.zeros((n, 3))}, "cross"),
        ({"active": np.ones(n)}, "active"),
        ({"tau": np.zeros((2, n)).T}, "tau"),
        ({"dt": 0.0}, "dt"),
        ({"dt": math.nan}, "dt"),
    ):
        args = {"eta": eta, "wheel_speed": None, "cmd": cmd, "cross": crs, "dt": DT,
                "active": active, "tau": tau, "saturated": sat, **bad}  # fmt: skip
        for method in (batch.step, batch.bind):
            with pytest.raises(ControllerError, match=rf"^{name}\b"):
                method(**args)


# --- defaults, determinism, construction, bad input ------------------------------------------


def test_defaults_are_the_gains_of_the_mujoco_scenarios():
    """The class defaults are what the paper scenario tunes on the MuJoCo plant (issue 11), and
    they keep the sampled-loop condition 1 - dt (k + k_r / (M eps)) > 0 at 1 ms."""
    p = BacksteppingParams()
    assert (p.filter_bandwidth, p.k_omega, p.k_v) == (150.0, 40.0, 40.0)
    table = tomllib.loads((scenarios_dir() / "figure_eight.toml").read_text())
    for key, value in table["torque_layer"].get("backstepping", {}).items():
        assert getattr(p, key) == value, key
    kk, kr, eps = _channels(p)
    for inertia in (0.07, 0.2):  # the MMS's yaw inertia lies in between (models/mms/README.md)
        assert np.all(1.0 - DT * (kk + kr / (np.array([inertia, GEO["m"]]) * eps)) > 0.0)


def test_same_inputs_give_bit_identical_results():
    runs = [run([reduced()], [make_plant()], [step_command], 0.3)[0] for _ in "ab"]
    for key in ("tau", "eta", "dhat"):
        assert np.array_equal(runs[0][key], runs[1][key])


def test_from_geometry_reads_attributes():
    geo = SimpleNamespace(tau_max=4.0, **GEO)
    layer = BacksteppingTorque.from_geometry(BacksteppingParams(), geo)
    assert layer.tau_side_max == 8.0 and layer.I == GEO["I"]
    batch = BacksteppingBatch.from_geometry([BacksteppingParams()] * 3, geo)
    assert isinstance(batch, TorqueLayerBatch) and not batch.needs_wheel_speed
    assert batch.n == 3 and batch.tau_side_max == 8.0 and batch.diag.shape == (3, N_DIAG)
    assert batch.mu_hat.tolist() == [0.7] * 3 and not batch.mu_hat.flags.writeable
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
    with pytest.raises(ControllerError, match="a, b, g"):  # one robot of a batch needs them
        BacksteppingBatch([p, BacksteppingParams()], 14.0, 0.1, 0.125, 0.0625, 8.0)
    with pytest.raises(ControllerError, match=r"params\[1\] must be BacksteppingParams"):
        BacksteppingBatch([p, "fast"], 14.0, 0.1, 0.125, 0.0625, 8.0)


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
