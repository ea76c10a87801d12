"""Proposition 2 (corrected): the closed-loop identity, the (28) decomposition, Sigma and H,
the tuning, the steady-state bounds, and bad parameters, for one robot and for batches of robots
with different gains, tunings and references; a robot's bits alone and in any lane of a batch;
the status codes and their messages.

``parts`` below writes the paper's (18), (22), (25), (29)-(31) with the corrections of
docs/derivation.md equation by equation with numpy matrices; the (28) decomposition is checked on
it by finite differences, and the law's command must solve (34) written with it.
"""

from __future__ import annotations

import math
import re
from types import SimpleNamespace

import numpy as np
import pytest

from ssmr_mj.controllers.errors import ControllerError
from ssmr_mj.controllers.laws import CMD, N_CMD, KinematicLawBatch
from ssmr_mj.controllers.references import (
    Circle,
    FigureEight,
    FixedPoint,
    Line,
    RefArrays,
    ReferenceBatch,
    RefSample,
)
from ssmr_mj.controllers.se2 import J, R, Theta, dTheta, wrap_angle
from ssmr_mj.controllers.transverse import (
    STATUS_H_SINGULAR,
    STATUS_NONFINITE_COMMAND,
    STATUS_PHI,
    AdaptiveTuning,
    ConstantTuning,
    KinematicLaw,
    TransverseBatch,
    TransverseController,
    TransverseParams,
    check_phi,
    check_tuning,
    det_h_on_circle,
)

# ------------------------------------------------------------------------------------------------
# Reference implementation (numpy, one equation per line)
# ------------------------------------------------------------------------------------------------


def mats(ev):
    P1 = np.array(ev.phi1).reshape(2, 2)
    P2 = np.array(ev.phi2).reshape(2, 2)
    D1 = np.array(ev.dphi1).reshape(2, 2)
    D2 = np.array(ev.dphi2).reshape(2, 2)
    return P1, P2, D1, D2


def x_d_of(P1, P2, xi):
    """(25)."""
    return np.r_[P1 @ xi, 0.5 * xi @ P2 @ xi]


def parts(params, tuning, xi, zs, zsd, q, ref):
    """q~, x_d, z, Sigma, H, f_Phi, f_r, dbar of (18)-(31) (corrected)."""
    P1, P2, D1, D2 = mats(tuning.evaluate(zs))
    q_r = ref.q
    qt = Theta(q_r[0]).T @ (q - q_r)  # corrected (18)
    qt[0] = wrap_angle(qt[0])
    xd = x_d_of(P1, P2, xi)
    z = qt - Theta(qt[0] - xd[0]) @ xd  # (22)
    z1 = z[0]
    xd23 = xd[1:]
    Sig = np.zeros((3, 3))  # (29)
    Sig[0, 0] = 1.0
    Sig[1:, 0] = -R(z1) @ J @ xd23
    Sig[1:, 1:] = R(z1)
    S_xd = np.array([[1.0, 0.0], [0.0, math.cos(xd[0])], [0.0, math.sin(xd[0])]])
    H = np.c_[S_xd, -np.r_[P1, (xi @ P2)[None, :]] @ J @ xi]  # (30)
    P1d, P2d = D1 * zsd, D2 * zsd  # Phi-dot = dPhi/dz_s z_s-dot
    f_phi = np.r_[  # corrected (31)
        -(np.array([1.0, 0.0]) @ P1d @ xi),
        R(z1)
        @ (
            J @ xd23 * (np.array([1.0, 0.0]) @ P1d @ xi)
            - np.r_[np.array([0.0, 1.0]) @ P1d @ xi, 0.5 * xi @ P2d @ xi]
        ),
    ]
    w_r = ref.dq[0]
    f_d = np.r_[-w_r, -J @ qt[1:] * w_r - R(q_r[0]).T @ ref.dq[1:]]  # (20)
    f_r = f_d + dTheta(z1) @ xd * w_r  # (23)
    dbar = np.array([0.0, -math.sin(qt[0]), math.cos(qt[0])])
    return qt, xd, z, Sig, H, f_phi, f_r, dbar


def law_reference(params, tuning, xi, zs, zsd, q, ref):
    """Corrected (34): (eta*, Omega) = (Sigma H)^-1 (-K z - f_Phi - f_r - rho dbar f_s(dbar^T z))"""
    qt, xd, z, Sig, H, f_phi, f_r, dbar = parts(params, tuning, xi, zs, zsd, q, ref)
    y = dbar @ z
    fs = params.rho * y / (params.rho * abs(y) + params.eps_s)  # (36)
    rhs = -params.K_matrix @ z - f_phi - f_r - params.rho * dbar * fs
    u = np.linalg.solve(Sig @ H, rhs)
    cross = (Sig @ H)[:, :2].T @ z
    return u, qt, xd, z, cross


def robust(params, z, qt):
    dbar = np.array([0.0, -math.sin(qt[0]), math.cos(qt[0])])
    y = dbar @ z
    return params.rho * dbar * params.rho * y / (params.rho * abs(y) + params.eps_s), dbar


# ------------------------------------------------------------------------------------------------
# Closed loop on the unicycle (inline plant), RK4 on (q, xi, z_s, z_s') with the law at each stage
# ------------------------------------------------------------------------------------------------


def closed_loop(ctrl, ref, q0, t_end, dt, vy=None):
    """RK4 of q' = Theta(q) (omega, v_x, v_y(t)), xi' = J xi Omega, (45); returns log arrays."""
    xi0, zs0, zsd0 = ctrl.state
    x = np.r_[q0, xi0, zs0, zsd0]
    T = ctrl.params.T
    eps = ctrl.params.eps

    def f(t, x):
        xi = x[3:5] / np.linalg.norm(x[3:5])
        ctrl.set_state(xi, x[5], x[6])
        cmd = ctrl.compute(x[:3], ref.sample(t))
        v_y = 0.0 if vy is None else vy(t)
        c, s = math.cos(x[0]), math.sin(x[0])
        z = cmd.z
        u = math.sqrt(z[1] ** 2 + z[2] ** 2 + eps**2)
        return np.r_[
            cmd.omega,
            cmd.v_x * c - v_y * s,
            cmd.v_x * s + v_y * c,
            -xi[1] * cmd.Omega,
            xi[0] * cmd.Omega,
            x[6],
            (u - x[5] - 2.0 * T * x[6]) / T**2,
        ], cmd

    n = round(t_end / dt)
    log = {k: [] for k in ("t", "q", "z", "qt", "zs", "phi", "cmd", "vy")}
    for k in range(n + 1):
        t = k * dt
        k1, cmd = f(t, x)
        log["t"].append(t)
        log["q"].append(x[:3].copy())
        log["z"].append(cmd.z)
        log["qt"].append(cmd.q_tilde)
        log["zs"].append(x[5])
        log["phi"].append(cmd.phi)
        log["cmd"].append((cmd.omega, cmd.v_x, cmd.Omega))
        log["vy"].append(0.0 if vy is None else vy(t))
        if k == n:
            break
        k2, _ = f(t + dt / 2, x + dt / 2 * k1)
        k3, _ = f(t + dt / 2, x + dt / 2 * k2)
        k4, _ = f(t + dt, x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return {k: np.array(v) for k, v in log.items()}


@pytest.fixture(scope="module")
def paper_run():
    """The paper's Sec. IV set-up on the unicycle: figure-eight, q(0) = (0, 1, -1), 20 s."""
    ctrl = TransverseController(TransverseParams())
    return ctrl, closed_loop(ctrl, FigureEight(), np.array([0.0, 1.0, -1.0]), 20.0, 0.005)


def _zdot_residual(ctrl, log, with_vy):
    dt = log["t"][1] - log["t"][0]
    z = log["z"]
    zdot = (z[2:] - z[:-2]) / (2 * dt)
    K = ctrl.params.K_matrix
    res = []
    for k in range(1, len(z) - 1):
        rb, dbar = robust(ctrl.params, z[k], log["qt"][k])
        pred = -K @ z[k] - rb + (dbar * log["vy"][k] if with_vy else 0.0)
        res.append(zdot[k - 1] - pred)
    return np.array(res), zdot


def test_closed_loop_identity_unicycle(paper_run):
    """z' = -K z - rho dbar f_s(dbar^T z) along the whole run (catches any sign slip)."""
    ctrl, log = paper_run
    res, zdot = _zdot_residual(ctrl, log, with_vy=False)
    scale = np.abs(zdot).max()
    assert scale > 0.5  # the run has a real transient
    assert np.abs(res).max() < 1e-4 * scale
    # and the run is not trivial: the law acted, the oscillator turned
    assert np.ptp(log["cmd"][:, 2]) > 0.1


def test_closed_loop_identity_with_lateral_velocity():
    """With v_y injected (kinematics (3)): z' = -K z + dbar v_y - rho dbar f_s(dbar^T z)."""
    ctrl = TransverseController(TransverseParams())
    log = closed_loop(
        ctrl,
        FigureEight(),
        np.array([0.3, 0.2, 0.5]),
        8.0,
        0.005,
        vy=lambda t: 0.1 * math.sin(1.3 * t) + 0.05,
    )
    res, zdot = _zdot_residual(ctrl, log, with_vy=True)
    assert np.abs(res).max() < 1e-4 * np.abs(zdot).max()
    # without the d term the identity must fail: the disturbance is visible in z'
    res0, _ = _zdot_residual(ctrl, log, with_vy=False)
    assert np.abs(res0).max() > 100 * np.abs(res).max()


class GeneralAdaptive:
    """(47)-(48) through the general Tuning path (not the controller's inlined AdaptiveTuning)."""

    def __init__(self):
        self._a = AdaptiveTuning()

    def evaluate(self, z_s):
        return self._a.evaluate(z_s)


MIXED_PARAMS = (
    TransverseParams(K=(1.0, 0.2, 0.0, -0.1, 2.0, 0.3, 0.0, 0.1, 1.5), rho=0.3),
    TransverseParams(),
    TransverseParams(K=(2.0, 0.5, 1.2), rho=0.1, eps_s=0.02, T=0.8, c11a=1.0, c11b=4.0, c22=0.7),
    TransverseParams(K=(0.8, 1.5, 1.0), rho=0.4, zs0=0.5, eps=0.05, xi0=(0.6, 0.8)),
    TransverseParams(rho=0.0),
)
MIXED_TUNINGS = (
    None,
    GeneralAdaptive(),
    None,
    ConstantTuning((1.2, 0.0, 0.0, 0.3), (0.0, 0.2, 0.2, 0.0)),
    ConstantTuning((0.9, 0.0, 0.0, 0.25), (0.0, 0.1, 0.1, 0.0)),
)


@pytest.mark.parametrize("n", [1, 5])
def test_command_solves_the_corrected_34(n):
    """(Sigma H)(eta*, Omega) = -K z - f_Phi - f_r - rho dbar f_s(dbar^T z) with the equations in
    matrix form, and q~, x_d, z, cross as defined; n = 1: the single-robot API over the inline
    (47)-(48), the general Tuning path and constant Phi; n = 5: a batch, mixed gains and tunings."""
    rng = np.random.default_rng(1)
    refs = [FigureEight(), Circle(0.8, -0.3, (0.1, 0.2), 0.4), FixedPoint((0.3, 0.1, -0.2))]
    if n == 1:
        laws = [
            TransverseController(MIXED_PARAMS[0], t)
            for t in (None, GeneralAdaptive(), MIXED_TUNINGS[3])
        ]
    else:
        batch = TransverseBatch(MIXED_PARAMS, MIXED_TUNINGS)
        out, status = np.zeros((n, N_CMD)), np.zeros(n, dtype=np.int32)
    for it in range(300 if n == 1 else 120):
        samples = [refs[(it + i) % 3].sample(rng.uniform(0, 40)) for i in range(n)]
        a = rng.uniform(0, 2 * math.pi, n)
        xi = np.c_[np.cos(a), np.sin(a)]
        zs = np.exp(rng.uniform(math.log(0.05), math.log(3.0), n))
        zsd = rng.normal(0, 0.5, n)
        q = np.array([s.q for s in samples]) + rng.normal(0, 0.5, (n, 3))
        if n == 1:
            law = laws[it % 3]
            law.set_state(xi[0], zs[0], zsd[0])
            cmd = law.compute(q[0], samples[0])
            rows = np.r_[cmd.omega, cmd.v_x, cmd.Omega, cmd.q_tilde, cmd.z, cmd.x_d, cmd.cross][
                None
            ]
            params, tunings = [MIXED_PARAMS[0]], [law.tuning]
        else:
            batch.set_state(xi, zs, zsd)
            batch.compute(q, RefArrays.of(samples), np.ones(n, bool), out, status)
            assert not status.any()
            c = CMD
            rows = np.c_[out[:, :3], out[:, c["q_tilde"]], out[:, c["z"]], out[:, c["x_d"]],
                         out[:, c["cross"]]]  # fmt: skip
            params, tunings = MIXED_PARAMS, batch.tunings
        for i in range(n):
            u, qt, xd, z, cross = law_reference(params[i], tunings[i], xi[i], zs[i], zsd[i],
                                                q[i], samples[i])  # fmt: skip
            got = rows[i]
            assert np.allclose(got[:3], u, rtol=1e-9, atol=1e-9 * (1 + np.abs(u).max()))
            assert np.allclose(got[3:6], qt, atol=1e-12)
            assert np.allclose(got[9:12], xd, atol=1e-12)
            assert np.allclose(got[6:9], z, atol=1e-12)
            assert np.allclose(got[12:14], cross, atol=1e-9 * (1 + np.abs(cross).max()))


def test_compute_is_pure_and_deterministic():
    ctrl = TransverseController()
    ref = FigureEight().sample(3.0)
    q = np.array([0.1, 0.5, 0.2])
    a = ctrl.compute(q, ref)
    b = ctrl.compute(q, ref)
    assert ctrl.state[1] == 1.0 and ctrl.state[2] == 0.0
    assert (a.omega, a.v_x, a.Omega) == (b.omega, b.v_x, b.Omega)
    assert np.array_equal(a.z, b.z)


def test_det_sigma_is_one_and_H_invertible():
    rng = np.random.default_rng(2)
    params = TransverseParams()
    tuning = AdaptiveTuning()
    for _ in range(200):
        ref = FigureEight().sample(rng.uniform(0, 30))
        a = rng.uniform(0, 2 * math.pi)
        xi = np.array([math.cos(a), math.sin(a)])
        zs = float(np.exp(rng.uniform(math.log(0.08), math.log(5.0))))
        q = ref.q + rng.normal(0, 1.0, 3)
        _, _, _, Sig, H, _, _, _ = parts(params, tuning, xi, zs, 0.0, q, ref)
        assert abs(np.linalg.det(Sig) - 1.0) < 1e-12
    # H over the whole admissible z_s range and the whole circle |xi| = 1: det H > 0, bounded away
    for zs in np.geomspace(0.01, 100.0, 200):
        d = det_h_on_circle(tuning.evaluate(float(zs)), 1440)
        assert d.min() > 0.0
    # the closed form det H = n2 sin(x_d1) - n3 cos(x_d1) equals the 3x3 determinant of (30)
    ev = tuning.evaluate(0.7)
    P1, P2, _, _ = mats(ev)
    closed = det_h_on_circle(ev, 12)
    for k, a in enumerate(np.arange(12) * math.pi / 6):
        xi = np.array([math.cos(a), math.sin(a)])
        xd = x_d_of(P1, P2, xi)
        S_xd = np.array([[1.0, 0.0], [0.0, math.cos(xd[0])], [0.0, math.sin(xd[0])]])
        H = np.c_[S_xd, -np.r_[P1, (xi @ P2)[None, :]] @ J @ xi]
        assert abs(np.linalg.det(H) - closed[k]) < 1e-12


def test_printed_conditions_are_not_sufficient_and_are_caught():
    """(32)-(33) hold, but 1phi21 > 0 lets det H vanish on the circle: refused at construction."""
    tun = ConstantTuning((1.0, 0.0, 1.5, 0.3), (0.0, 0.1, 0.1, 0.0))
    d = det_h_on_circle(tun.evaluate(1.0))
    assert d.min() < 0.0 < d.max()
    with pytest.raises(ControllerError, match="H singular"):
        TransverseController(tuning=tun)
    with pytest.raises(ControllerError, match="H singular"):
        check_tuning(tun, 0.1, 1.0)


def test_phi_dot_analytic_vs_finite_differences():
    tun = AdaptiveTuning(0.75, 6.0, 1.0)
    h = 1e-6
    for zs in np.geomspace(0.02, 3.0, 60):
        ev = tun.evaluate(float(zs))
        lo, hi = tun.evaluate(float(zs) - h), tun.evaluate(float(zs) + h)
        for name in ("phi1", "phi2"):
            fd = (np.array(getattr(hi, name)) - np.array(getattr(lo, name))) / (2 * h)
            an = np.array(getattr(ev, "d" + name))
            assert np.allclose(an, fd, rtol=1e-6, atol=1e-7), (zs, name)


def test_z_dot_decomposition_28_vs_finite_differences():
    """z' = Sigma H (eta*, Omega) + f_Phi + f_r + d along random motions of (q, xi, z_s, t)."""
    rng = np.random.default_rng(3)
    params = TransverseParams()
    tuning = AdaptiveTuning()
    ref_tr = FigureEight()
    h = 1e-5
    for _ in range(100):
        t = rng.uniform(0, 30)
        a = rng.uniform(0, 2 * math.pi)
        xi = np.array([math.cos(a), math.sin(a)])
        zs = float(np.exp(rng.uniform(math.log(0.1), math.log(2.0))))
        zsd = rng.normal(0, 0.3)
        q = ref_tr.sample(t).q + rng.normal(0, 0.4, 3)
        w, vx, vy, Om = rng.normal(0, 1.0, 4)
        qdot = Theta(q[0]) @ np.array([w, vx, vy])  # SSMR kinematics (1)
        xidot = J @ xi * Om

        def z_at(s, q=q, qdot=qdot, xi=xi, xidot=xidot, zs=zs, zsd=zsd, t=t):
            out = parts(
                params,
                tuning,
                xi + s * xidot,
                zs + s * zsd,
                0.0,
                q + s * qdot,
                ref_tr.sample(t + s),
            )
            return out[2]

        fd = (z_at(h) - z_at(-h)) / (2 * h)
        ref = ref_tr.sample(t)
        _, _, _, Sig, H, f_phi, f_r, dbar = parts(params, tuning, xi, zs, zsd, q, ref)
        pred = Sig @ H @ np.array([w, vx, Om]) + f_phi + f_r + dbar * vy
        assert np.allclose(fd, pred, atol=1e-6 * (1 + np.abs(pred).max())), (fd, pred)


def test_steady_state_bounds_43_44_46():
    """Runner-style loop (compute, exact unicycle arc, advance) for 60 s of the paper's run."""
    params = TransverseParams()
    ctrl = TransverseController(params)
    ref = FigureEight()
    q = np.array([0.0, 1.0, -1.0])
    dt = 0.01
    n = 6000
    qt_norm, z_norm, eps1, zs = [], [], [], []
    for k in range(n):
        cmd = ctrl.compute(q, ref.sample(k * dt))
        w, v = cmd.omega, cmd.v_x
        th = q[0]
        if abs(w) > 1e-9:  # exact arc of the unicycle for a held (omega, v)
            q = q + np.array(
                [w * dt, v / w * (math.sin(th + w * dt) - math.sin(th)),
                 -v / w * (math.cos(th + w * dt) - math.cos(th))]
            )  # fmt: skip
        else:
            q = q + np.array([0.0, v * dt * math.cos(th), v * dt * math.sin(th)])
        ctrl.advance(dt)
        p11, p22, q12, q22 = cmd.phi
        eps1.append(math.sqrt(p11**2 + p22**2 + q12**2 + 0.25 * q22**2 + q22 * q12))  # (44)
        qt_norm.append(np.linalg.norm(cmd.q_tilde))
        z_norm.append(np.linalg.norm(cmd.z))
        zs.append(cmd.z_s)
    qt_norm, z_norm, eps1, zs = map(np.array, (qt_norm, z_norm, eps1, zs))
    # ||q~|| <= ||z|| + ||x_d|| <= ||z|| + eps1 at every sample (q~ = z o x_d)
    assert np.all(qt_norm <= z_norm + eps1 + 1e-12)
    steady = slice(n // 2, n)
    # (42) with the corrected eps2 = sqrt(eps_s / lambda), and (43)
    assert z_norm[steady].max() <= params.eps2
    assert np.all(qt_norm[steady] <= eps1[steady] + params.eps2)
    # (46): z_s -> <= eps2 + eps; on the unicycle z -> 0 so z_s -> eps itself
    assert zs[steady].max() <= params.eps2 + params.eps
    assert abs(zs[-1] - params.eps) < 1e-3
    # the transient was real: the error started large and the oscillator shrank with z_s
    assert qt_norm[0] > 1.5 and eps1[0] > 5 * eps1[-1]


def test_advance_keeps_unit_xi_and_filter_is_exact():
    ctrl = TransverseController()
    ref = FixedPoint((0.0, 0.0, 0.0)).sample(0.0)
    q = np.array([0.2, 0.3, -0.1])
    cmd = ctrl.compute(q, ref)
    for _ in range(10000):
        ctrl.advance(0.01)
    xi, zs, zsd = ctrl.state
    assert abs(np.linalg.norm(xi) - 1.0) < 1e-14
    # xi turned by Omega * 100 s
    ang = math.atan2(xi[1], xi[0]) - math.atan2(0.0, -1.0)
    assert abs(wrap_angle(ang - cmd.Omega * 100.0)) < 1e-9
    # filter with a held input u: the exact solution in one step equals many small steps
    u = math.sqrt(cmd.z[1] ** 2 + cmd.z[2] ** 2 + ctrl.params.eps**2)
    assert abs(zs - u) < 1e-12 and abs(zsd) < 1e-12
    a = TransverseController()
    b = TransverseController()
    a.compute(q, ref)
    b.compute(q, ref)
    a.advance(0.8)
    for _ in range(800):
        b.advance(0.001)
    assert np.allclose(a.state[0], b.state[0], atol=1e-12)
    assert abs(a.state[1] - b.state[1]) < 1e-12 and abs(a.state[2] - b.state[2]) < 1e-12
    # and it solves (45): compare with a fine RK4 of T^2 z'' + 2T z' + z = u
    T = ctrl.params.T
    y = np.array([1.0, 0.0])
    hh = 1e-3
    for _ in range(800):

        def fy(y):
            return np.array([y[1], (u - y[0] - 2 * T * y[1]) / T**2])

        k1 = fy(y)
        k2 = fy(y + hh / 2 * k1)
        k3 = fy(y + hh / 2 * k2)
        k4 = fy(y + hh * k3)
        y = y + hh / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert abs(a.state[1] - y[0]) < 1e-10 and abs(a.state[2] - y[1]) < 1e-10


def test_reset_and_errors_of_the_interface():
    ctrl = TransverseController()
    ref = FigureEight().sample(0.0)
    with pytest.raises(ControllerError, match="advance"):
        ctrl.advance(0.01)
    ctrl.compute(np.array([0.0, 1.0, -1.0]), ref)
    ctrl.advance(0.5)
    ctrl.reset()
    xi, zs, zsd = ctrl.state
    assert xi.tolist() == [-1.0, 0.0] and zs == 1.0 and zsd == 0.0
    with pytest.raises(ControllerError, match="q must be finite"):
        ctrl.compute(np.array([0.0, math.nan, 0.0]), ref)
    with pytest.raises(ControllerError, match="q must"):
        ctrl.compute(np.array([0.0, 1.0]), ref)
    with pytest.raises(ControllerError, match="dtau"):
        ctrl.compute(np.array([0.0, 1.0, -1.0]), ref)
        ctrl.advance(-0.1)
    with pytest.raises(ControllerError, match="dtau"):
        ctrl.advance(math.nan)
    with pytest.raises(ControllerError, match="unit norm"):
        ctrl.set_state([1.0, 1.0], 1.0, 0.0)
    with pytest.raises(ControllerError, match="z_s"):
        ctrl.set_state([1.0, 0.0], -1.0, 0.0)
    bad = RefSample(0.0, np.array([0.0, 0.0, math.inf]), np.zeros(3), np.zeros(3), 0, 0, 0, 0)
    with pytest.raises(ControllerError, match=r"ref\.q"):
        ctrl.compute(np.zeros(3), bad)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"eps_s": 0.0}, "eps_s"),
        ({"eps_s": -1.0}, "eps_s"),
        ({"T": 0.0}, "T"),
        ({"rho": -0.1}, "rho"),
        ({"eps": 0.0}, "eps"),
        ({"c11a": 0.0}, "c11a"),
        ({"c11b": -2.0}, "c11b"),
        ({"c22": 0.0}, "c22"),
        ({"zs0": 0.0}, "zs0"),
        ({"xi0": (1.0, 1.0)}, "xi0"),
        ({"xi0": (math.nan, 0.0)}, "xi0"),
        ({"K": (1.0, -1.0, 1.0)}, "K"),
        ({"K": (1.0, 1.0)}, "K"),
        ({"K": (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, math.nan)}, "K"),
        ({"K": (0.1, 3.0, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 1.0)}, "K"),  # Hurwitz, K + K^T indefinite
        ({"rho": math.inf}, "rho"),
        ({"T": "fast"}, "T"),
    ],
)
def test_bad_parameters_name_the_parameter(kwargs, name):
    with pytest.raises(ControllerError, match=rf"^{name}\b"):
        TransverseParams(**kwargs)


def test_tuning_conditions_checked_at_construction_and_running():
    with pytest.raises(ControllerError, match=r"\(33\).*2phi12"):
        TransverseController(tuning=ConstantTuning((1.0, 0.0, 0.0, 0.2), (0.0, 0.3, 0.3, 0.0)))
    with pytest.raises(ControllerError, match=r"\(32\).*1phi22"):
        TransverseController(tuning=ConstantTuning((1.0, 0.0, 0.0, -0.2), (0.0, 0.1, 0.1, 0.0)))
    with pytest.raises(ControllerError, match=r"\(32\)"):
        TransverseController(tuning=ConstantTuning((1.6, 0.0, 0.0, 0.2), (0.0, 0.1, 0.1, 0.0)))

    class Shrinking(AdaptiveTuning):
        """Admissible on the checked range, not below it (1phi22 <= 0 for z_s < 0.001)."""

        def evaluate(self, z_s):
            ev = super().evaluate(z_s)
            return ev._replace(phi1=(ev.phi1[0], 0.0, 0.0, z_s - 0.001))

    ctrl = TransverseController(TransverseParams(zs0=0.5, eps=0.01), tuning=Shrinking())
    ctrl.set_state([1.0, 0.0], 0.0005, 0.0)  # outside the admissible range: caught while running
    with pytest.raises(ControllerError, match=r"\(32\).*1phi22"):
        ctrl.compute(np.zeros(3), FixedPoint().sample(0.0))


def _runner_loop(ctrl, ref, q, n, dt):
    """compute, exact unicycle arc, advance (the runner's order); returns per-tick arrays."""
    out = []
    for k in range(n):
        cmd = ctrl.compute(q, ref.sample(k * dt))
        w, v, th = cmd.omega, cmd.v_x, q[0]
        if abs(w) > 1e-9:
            q = q + np.array(
                [w * dt, v / w * (math.sin(th + w * dt) - math.sin(th)),
                 -v / w * (math.cos(th + w * dt) - math.cos(th))]
            )  # fmt: skip
        else:
            q = q + np.array([0.0, v * dt * math.cos(th), v * dt * math.sin(th)])
        ctrl.advance(dt)
        out.append(np.r_[q, cmd.omega, cmd.v_x, cmd.Omega, cmd.z, cmd.z_s, cmd.phi])
    return np.array(out)


def test_point_stabilisation_is_practical():
    """A fixed pose (v_r = 0, where Kanayama's law cannot converge): |z| -> ~0 and the pose error
    settles inside the transverse function's envelope eps1(z_s) of (44)."""
    ctrl = TransverseController()
    assert isinstance(ctrl, KinematicLaw)
    log = _runner_loop(ctrl, FixedPoint((0.5, 0.3, -0.2)), np.array([0.0, 1.0, -1.0]), 4000, 0.01)
    z = log[:, 6:9]
    zs = log[:, 9]
    p11, p22, q12 = log[:, 10], log[:, 11], log[:, 12]
    eps1 = np.sqrt(p11**2 + p22**2 + q12**2)
    qt_end = np.linalg.norm(
        ctrl.compute(log[-1, :3], FixedPoint((0.5, 0.3, -0.2)).sample(0)).q_tilde
    )
    assert np.linalg.norm(z[-1]) < 1e-3
    assert qt_end <= eps1[-1] + np.linalg.norm(z[-1]) + 1e-12
    assert abs(zs[-1] - ctrl.params.eps) < 1e-2
    assert np.linalg.norm(log[0, :3] - np.array([0.5, 0.3, -0.2])) > 1.0  # it did travel


def test_runs_are_bit_identical():
    a = _runner_loop(TransverseController(), FigureEight(), np.array([0.0, 1.0, -1.0]), 300, 0.01)
    b = _runner_loop(TransverseController(), FigureEight(), np.array([0.0, 1.0, -1.0]), 300, 0.01)
    assert np.array_equal(a, b)


# ------------------------------------------------------------------------------------------------
# Batches: the closed-loop identity for N robots, bits independent of the lane, inactive robots,
# status codes
# ------------------------------------------------------------------------------------------------


def closed_loop_batch(batch, refs, q0, t_end, dt, vy=None):
    """RK4 of N unicycles (q' = Theta(q) (omega, v_x, v_y_i(t))), each with its oscillator and
    filter, all through one TransverseBatch; returns per-robot log arrays (like closed_loop)."""
    n = batch.n
    rb = ReferenceBatch(refs)
    x = np.c_[q0, batch.state]
    T = np.array([p.T for p in batch.params])[:, None]
    eps = np.array([p.eps for p in batch.params])
    out, status, active = np.zeros((n, N_CMD)), np.zeros(n, dtype=np.int32), np.ones(n, bool)

    def f(t, x):
        xi = x[:, 3:5] / np.linalg.norm(x[:, 3:5], axis=1, keepdims=True)
        batch.set_state(xi, x[:, 5], x[:, 6])
        batch.compute(x[:, :3].copy(), rb.sample(np.full(n, t)), active, out, status)
        assert not status.any()
        v_y = np.zeros(n) if vy is None else vy(t)
        c, s = np.cos(x[:, 0]), np.sin(x[:, 0])
        w, v, Om = out[:, 0], out[:, 1], out[:, 2]
        z = out[:, CMD["z"]]
        u = np.sqrt(z[:, 1] ** 2 + z[:, 2] ** 2 + eps**2)
        rate = np.c_[w, v * c - v_y * s, v * s + v_y * c, -xi[:, 1] * Om, xi[:, 0] * Om, x[:, 6],
                     (u - x[:, 5] - 2.0 * T[:, 0] * x[:, 6]) / T[:, 0] ** 2]  # fmt: skip
        return rate, out.copy()

    steps = round(t_end / dt)
    logs = {k: [] for k in ("z", "qt", "vy", "Omega")}
    for k in range(steps + 1):
        t = k * dt
        k1, o = f(t, x)
        logs["z"].append(o[:, CMD["z"]])
        logs["qt"].append(o[:, CMD["q_tilde"]])
        logs["Omega"].append(o[:, CMD["Omega"]])
        logs["vy"].append(np.zeros(n) if vy is None else vy(t))
        if k == steps:
            break
        k2, _ = f(t + dt / 2, x + dt / 2 * k1)
        k3, _ = f(t + dt / 2, x + dt / 2 * k2)
        k4, _ = f(t + dt, x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    arr = {k: np.array(v) for k, v in logs.items()}
    return [
        {"t": np.arange(steps + 1) * dt, "z": arr["z"][:, i], "qt": arr["qt"][:, i],
         "vy": arr["vy"][:, i], "Omega": arr["Omega"][:, i]}
        for i in range(n)
    ]  # fmt: skip


def test_closed_loop_identity_for_a_batch_of_different_robots():
    """z' = -K z + dbar v_y - rho dbar f_s(dbar^T z) for each robot of one batch: its own gains,
    tuning, reference, start and lateral velocity (catches a lane reading another's row)."""
    params = [MIXED_PARAMS[i] for i in (0, 2, 3)]
    tunings = [MIXED_TUNINGS[i] for i in (0, 2, 3)]
    batch = TransverseBatch(params, tunings)
    refs = [FigureEight(), Circle(0.9, 0.25, (0.2, -0.1), 1.0), FigureEight(0.5, 0.9, 0.37, 0.29)]
    q0 = np.array([[0.0, 1.0, -1.0], [0.5, -0.4, 0.8], [-0.3, 0.6, 0.2]])
    amp = np.array([0.0, 0.08, 0.05])
    logs = closed_loop_batch(batch, refs, q0, 6.0, 0.005, vy=lambda t: amp * np.sin(1.3 * t + 0.2))
    for p, log in zip(params, logs, strict=True):
        res, zdot = _zdot_residual(SimpleNamespace(params=p), log, with_vy=True)
        assert np.abs(zdot).max() > 0.3  # a real transient
        assert np.abs(res).max() < 1e-4 * np.abs(zdot).max()
        assert np.ptp(log["Omega"]) > 0.05  # the oscillator turned


def _runner_batch(batch: TransverseBatch, refs, q0: np.ndarray, n_ticks: int, dt: float):
    """The runner's order for a batch (sample, compute, unicycle arc, advance); rows per tick."""
    n = batch.n
    rb = ReferenceBatch(refs)
    q = q0.copy()
    out, status, active = np.zeros((n, N_CMD)), np.zeros(n, dtype=np.int32), np.ones(n, bool)
    rows = np.empty((n_ticks, n, N_CMD + 4))
    for k in range(n_ticks):
        batch.compute(q, rb.sample(np.full(n, k * dt)), active, out, status)
        assert not status.any()
        for i in range(n):
            w, v, th = out[i, 0], out[i, 1], q[i, 0]
            q[i] = q[i] + np.array(
                [w * dt, v / w * (math.sin(th + w * dt) - math.sin(th)),
                 -v / w * (math.cos(th + w * dt) - math.cos(th))]
            )  # fmt: skip
        batch.advance(np.full(n, dt), active)
        rows[k] = np.c_[out, batch.state]
    return rows


MIXED_REFS = (
    FigureEight(),
    Circle(0.8, -0.3, (0.1, 0.2), 0.4),
    Line(0.25, 2.5, (1.0, -1.0)),
    FixedPoint((0.3, 0.1, -0.2)),
    FigureEight(0.6, 0.4, 0.6, 0.2),
)
MIXED_Q0 = np.array(
    [[0.0, 1.0, -1.0], [0.4, 0.5, 0.9], [2.0, 1.3, -0.6], [-0.5, 0.4, 0.3], [0.1, 0.2, 0.1]]
)


@pytest.fixture(scope="module")
def transverse_alone():
    """Each mixed robot alone, through the single-robot API (the runner's loop of today)."""
    out = []
    for p, t, ref, q0 in zip(MIXED_PARAMS, MIXED_TUNINGS, MIXED_REFS, MIXED_Q0, strict=True):
        law = TransverseController(p, t)
        q = q0.copy()
        rows = []
        for k in range(300):
            cmd = law.compute(q, ref.sample(k * 0.01))
            w, v, th = cmd.omega, cmd.v_x, q[0]
            q = q + np.array(
                [w * 0.01, v / w * (math.sin(th + w * 0.01) - math.sin(th)),
                 -v / w * (math.cos(th + w * 0.01) - math.cos(th))]
            )  # fmt: skip
            law.advance(0.01)
            xi, zs, zsd = law.state
            row = np.r_[cmd.omega, cmd.v_x, cmd.Omega, cmd.q_tilde, cmd.z, cmd.x_d, cmd.xi,
                        cmd.z_s, cmd.z_s_dot, cmd.phi, cmd.cross, xi, zs, zsd]  # fmt: skip
            rows.append(row)
        out.append(np.array(rows))
    return out


@pytest.mark.parametrize("order", [(0, 1, 2, 3, 4), (4, 3, 0, 1, 2), (2, 4, 1, 3, 0)])
def test_a_robot_has_the_same_bits_alone_and_at_any_position_of_a_mixed_batch(
    transverse_alone, order
):
    batch = TransverseBatch([MIXED_PARAMS[j] for j in order], [MIXED_TUNINGS[j] for j in order])
    rows = _runner_batch(batch, [MIXED_REFS[j] for j in order], MIXED_Q0[list(order)], 300, 0.01)
    for pos, j in enumerate(order):
        want = transverse_alone[j]
        assert np.array_equal(rows[:, pos].view(np.int64), want.view(np.int64)), (pos, j)


def test_inactive_robots_are_untouched_and_not_checked():
    batch = TransverseBatch(MIXED_PARAMS[:3], MIXED_TUNINGS[:3])
    assert isinstance(batch, KinematicLawBatch)
    rb = ReferenceBatch(MIXED_REFS[:3])
    ref = rb.sample(np.array([1.0, 2.0, 3.0]))
    q = MIXED_Q0[:3].copy()
    q[1] = np.nan  # a diverged robot's pose: not read while it is inactive
    active = np.array([True, False, True])
    out = np.full((3, N_CMD), 7.0)
    status = np.full(3, 9, dtype=np.int32)
    state0, last0 = batch.state.copy(), batch.last.copy()
    batch.compute(q, ref, active, out, status)
    assert np.all(out[1] == 7.0) and status[1] == 9 and status[0] == status[2] == 0
    assert np.array_equal(batch.last[1], last0[1])
    batch.advance(np.array([0.01, math.nan, 0.01]), active)  # its dtau is not read either
    assert np.array_equal(batch.state[1], state0[1])
    assert not np.array_equal(batch.state[0], state0[0])
    with pytest.raises(ControllerError, match=r"^robot 1: q must be finite"):
        batch.compute(q, ref, np.ones(3, bool), out, status)
    with pytest.raises(ControllerError, match=r"^robot 1: advance: no command"):
        batch.advance(np.full(3, 0.01), np.ones(3, bool))
    with pytest.raises(ControllerError, match=r"^robot 2: dtau must be finite and >= 0"):
        batch.advance(np.array([0.01, 0.01, -1.0]), active)


class _SingularAbove:
    """(47)-(48) on the checked z_s range; above 200 m a constant Phi meeting (32)-(33) whose
    det H vanishes on the circle (the printed conditions are not sufficient)."""

    BAD = ConstantTuning((1.0, 0.0, 1.5, 0.3), (0.0, 0.1, 0.1, 0.0))

    def __init__(self):
        self._a = AdaptiveTuning()

    def evaluate(self, z_s):
        return self.BAD.evaluate(z_s) if z_s > 200.0 else self._a.evaluate(z_s)


class _Shrinking(AdaptiveTuning):
    """Admissible on the checked range, not below it (1phi22 <= 0 for z_s < 0.001)."""

    def evaluate(self, z_s):
        ev = super().evaluate(z_s)
        return ev._replace(phi1=(ev.phi1[0], 0.0, 0.0, z_s - 0.001))


def _singular_xi() -> np.ndarray:
    """A unit xi where det H of _SingularAbove.BAD vanishes (a root of det H on the circle)."""
    from scipy.optimize import brentq

    ev = _SingularAbove.BAD.evaluate(300.0)
    a = np.linspace(0.0, 2 * math.pi, 720, endpoint=False)
    d = det_h_on_circle(ev)
    k = int(np.flatnonzero(np.sign(d[:-1]) != np.sign(d[1:]))[0])
    root = brentq(lambda ang: _det_at(ev, ang), a[k], a[k + 1], xtol=1e-16)
    return np.array([math.cos(root), math.sin(root)])


def _det_at(ev, ang):
    """det H (30) at xi = (cos ang, sin ang), closed form (tested above against the 3x3 det)."""
    p11, p12, p21, p22 = ev.phi1
    q11, q12, q21, q22 = ev.phi2
    x1, x2 = math.cos(ang), math.sin(ang)
    xd1 = p11 * x1 + p12 * x2
    n2 = -p21 * x2 + p22 * x1
    n3 = x1 * (-q11 * x2 + q12 * x1) + x2 * (-q21 * x2 + q22 * x1)
    return n2 * math.sin(xd1) - n3 * math.cos(xd1)


def test_every_status_code_gives_the_single_robot_message():
    """A batch of four: ok, (32)-(33) violated (a tuning, and (47)-(48) driven to z_s < 0 by the
    filter), H singular, and a command that overflows. The batch goes on; describe(code, i) is
    the message the single-robot API raises for the same robot, in today's words."""
    params = [TransverseParams(), TransverseParams(zs0=0.5, eps=0.01), TransverseParams(),
              TransverseParams()]  # fmt: skip
    tunings = [None, _Shrinking(), _SingularAbove(), None]
    batch = TransverseBatch(params, tunings)
    singles = [TransverseController(p, t) for p, t in zip(params, tunings, strict=True)]
    xi_sing = _singular_xi()
    states = [((1.0, 0.0), 1.0, 0.0), ((1.0, 0.0), 0.0005, 0.0), (xi_sing, 300.0, 0.0),
              ((-1.0, 0.0), 1.0, 0.0)]  # fmt: skip
    for i, (xi, zs, zsd) in enumerate(states):
        batch.set_state_row(i, xi, zs, zsd)
        singles[i].set_state(xi, zs, zsd)
    q = np.array([[0.1, 0.5, 0.2], [0.0, 0.0, 0.0], [0.1, 0.5, 0.2], [0.7, 1.5e308, 1e307]])
    ref = FixedPoint().sample(0.0)
    out, status = np.zeros((4, N_CMD)), np.zeros(4, dtype=np.int32)
    batch.compute(q, RefArrays.of([ref] * 4), np.ones(4, bool), out, status)
    assert status.tolist() == [0, STATUS_PHI, STATUS_H_SINGULAR, STATUS_NONFINITE_COMMAND]
    assert batch.describe(0, 0) == "ok"
    for i in (1, 2):
        with pytest.raises(ControllerError) as exc:
            singles[i].compute(q[i], ref)
        assert batch.describe(int(status[i]), i) == str(exc.value)
    assert re.fullmatch(
        r"tuning \(32\): 1phi22 = -0\.0005 must be > 0 at z_s = 0\.0005 m", batch.describe(1, 1)
    )
    assert re.fullmatch(
        r"H is singular: det H = \S+ at z_s = 300\.0, xi = \(\S+, \S+\)", batch.describe(2, 2)
    )
    # a non-finite command is returned by the single-robot API (the runner stops on it)
    cmd = singles[3].compute(q[3], ref)
    assert not math.isfinite(cmd.omega + cmd.v_x)
    assert re.fullmatch(r"the kinematic law gave \[.*(nan|inf).*\]", batch.describe(3, 3))
    # (47)-(48) in the kernel: z_s driven below 0 by the filter (z_s' < 0 held)
    law = TransverseController()
    law.set_state((1.0, 0.0), 0.05, -2.0)
    law.compute(np.zeros(3), ref)
    law.advance(0.2)
    assert law.state[1] < 0.0
    with pytest.raises(ControllerError, match=r"^tuning \(32\): 1phi22 = -\S+ must be > 0"):
        law.compute(np.zeros(3), ref)


class _Above(AdaptiveTuning):
    """(47)-(48) on the checked z_s range; above 200 m the Phi ``ev``."""

    def __init__(self, ev):
        super().__init__()
        object.__setattr__(self, "ev", ev)

    def evaluate(self, z_s):
        return self.ev if z_s > 200.0 else super().evaluate(z_s)


def test_the_law_and_check_phi_refuse_the_same_phi():
    """(32)-(33) are one function for the law's every call and for check_phi: a Phi whose only
    fault is an infinite entry (1phi21 = inf passes every comparison) stops the robot with
    STATUS_PHI and check_phi's message, not with a non-finite command; and around the norm bound
    |(1phi11, 1phi12)| <= pi/2 the law refuses exactly the Phi that check_phi refuses."""
    ok = ConstantTuning().evaluate(1.0)
    inf = ok._replace(phi1=(ok.phi1[0], 0.0, math.inf, ok.phi1[3]))
    near = [ok._replace(phi1=(p11, 0.0, 0.0, 0.2)) for p11 in (
        math.pi / 2.0, math.nextafter(math.pi / 2.0, 4.0), 1.5707963267948970, 1.5707963267948983,
        1.58)]  # fmt: skip
    evs = [inf, *near]
    n = len(evs)
    batch = TransverseBatch([TransverseParams()] * n, [_Above(ev) for ev in evs])
    for i in range(n):
        batch.set_state_row(i, (1.0, 0.0), 300.0, 0.0)
    out, status = np.zeros((n, N_CMD)), np.zeros(n, dtype=np.int32)
    ref = RefArrays.of([FixedPoint().sample(0.0)] * n)
    batch.compute(np.zeros((n, 3)), ref, np.ones(n, bool), out, status)
    assert status[0] == STATUS_PHI
    assert batch.describe(STATUS_PHI, 0).startswith("tuning: Phi or dPhi/dz_s not finite")
    refused = []
    for ev in near:
        try:
            check_phi(ev, 300.0)
            refused.append(False)
        except ControllerError as exc:
            assert str(exc).startswith("tuning (32): |(1phi11, 1phi12)|")
            refused.append(True)
    assert refused[0] is False and refused[-1] is True
    assert (status[1:] == STATUS_PHI).tolist() == refused


def test_batch_arguments_are_checked_at_the_boundary():
    batch = TransverseBatch([TransverseParams()] * 2)
    ref = ReferenceBatch([FigureEight()] * 2).sample(np.zeros(2))
    q, out = np.zeros((2, 3)), np.zeros((2, N_CMD))
    status, active = np.zeros(2, dtype=np.int32), np.ones(2, bool)
    for kw, name in (
        ({"q": np.zeros((3, 3))}, "q"),
        ({"q": np.zeros((2, 3), dtype=np.float32)}, "q"),
        ({"out": np.zeros((2, 20))}, "out"),
        ({"status": np.zeros(2, dtype=np.int64)}, "status"),
        ({"active": np.ones(2, dtype=np.int32)}, "active"),
    ):
        args = {"q": q, "ref": ref, "active": active, "out": out, "status": status, **kw}
        with pytest.raises(ControllerError, match=rf"^{name} must"):
            batch.compute(**args)
    with pytest.raises(ControllerError, match=r"^ref must hold 2 robots, got 3"):
        batch.compute(q, RefArrays.empty(3), active, out, status)
    with pytest.raises(ControllerError, match=r"^robot 1: tuning \(32\)"):
        TransverseBatch([TransverseParams()] * 2, [None, ConstantTuning((1.0, 0.0, 0.0, -0.2))])
    with pytest.raises(ControllerError, match=r"^tunings must have 2 entries"):
        TransverseBatch([TransverseParams()] * 2, [None])
