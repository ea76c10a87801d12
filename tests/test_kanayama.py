"""Kanayama et al. (1990) on the unicycle: converges on a circle, its Lyapunov function never
increases, and its ``cross`` term is the V-dot coupling of a velocity error; for one robot and
for a batch of robots with different gains."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ssmr_mj.controllers.errors import ControllerError
from ssmr_mj.controllers.kanayama import (
    STATUS_NONFINITE_COMMAND,
    KanayamaBatch,
    KanayamaController,
    KanayamaParams,
)
from ssmr_mj.controllers.laws import N_CMD, KinematicLaw, KinematicLawBatch
from ssmr_mj.controllers.references import Circle, FigureEight, ReferenceBatch


def lyapunov(q, ref, p):
    th, X, Y = q
    c, s = math.cos(th), math.sin(th)
    dx, dy = ref.q[1] - X, ref.q[2] - Y
    ex, ey = c * dx + s * dy, -s * dx + c * dy
    et = ref.q[0] - th
    return 0.5 * (ex**2 + ey**2) + (1 - math.cos(et)) / p.ky


def rk4_unicycle(ctrl, ref, q, t_end, dt, err=lambda t: (0.0, 0.0)):
    def f(t, q):
        cmd = ctrl.compute(q, ref.sample(t))
        ew, ev = err(t)
        w, v = cmd.omega + ew, cmd.v_x + ev
        return np.array([w, v * math.cos(q[0]), v * math.sin(q[0])]), cmd

    ts, qs, cmds = [], [], []
    n = round(t_end / dt)
    for k in range(n + 1):
        t = k * dt
        k1, cmd = f(t, q)
        ts.append(t)
        qs.append(q.copy())
        cmds.append(cmd)
        if k == n:
            break
        k2, _ = f(t + dt / 2, q + dt / 2 * k1)
        k3, _ = f(t + dt / 2, q + dt / 2 * k2)
        k4, _ = f(t + dt, q + dt * k3)
        q = q + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return np.array(ts), np.array(qs), cmds


def test_converges_on_a_circle_with_monotone_lyapunov_function():
    p = KanayamaParams()
    ctrl = KanayamaController(p)
    assert isinstance(ctrl, KinematicLaw)
    ref = Circle(1.0, 0.3, (0.0, 0.0), 0.0)
    ts, qs, cmds = rk4_unicycle(ctrl, ref, np.array([0.8, 1.4, -0.5]), 40.0, 0.01)
    V = np.array([lyapunov(q, ref.sample(t), p) for t, q in zip(ts, qs, strict=True)])
    assert V[0] > 0.1
    assert np.all(np.diff(V) <= 1e-12)  # V' = -kx ex^2 - (ktheta/ky) v_r sin^2 e_theta <= 0
    final = cmds[-1].q_tilde
    assert np.abs(final).max() < 1e-3
    assert np.array_equal(cmds[-1].z, final)
    assert cmds[-1].Omega == 0.0 and math.isnan(cmds[-1].z_s)


def test_cross_is_the_v_dot_coupling():
    """With eta = eta_cmd + e, V' - V'(e = 0) = cross^T e (finite differences of V)."""
    p = KanayamaParams(1.5, 3.0, 2.5)
    ctrl = KanayamaController(p)
    ref_tr = FigureEight()
    rng = np.random.default_rng(5)
    h = 1e-6
    for _ in range(50):
        t = rng.uniform(0, 30)
        q = ref_tr.sample(t).q + rng.normal(0, 0.3, 3)
        cmd = ctrl.compute(q, ref_tr.sample(t))
        e = rng.normal(0, 0.5, 2)

        def vdot(e, q=q, cmd=cmd, t=t):
            w, v = cmd.omega + e[0], cmd.v_x + e[1]
            qd = np.array([w, v * math.cos(q[0]), v * math.sin(q[0])])
            return (
                lyapunov(q + h * qd, ref_tr.sample(t + h), p)
                - lyapunov(q - h * qd, ref_tr.sample(t - h), p)
            ) / (2 * h)

        assert abs(vdot(e) - vdot(np.zeros(2)) - cmd.cross @ e) < 1e-6
        assert vdot(np.zeros(2)) <= 1e-8  # and without e, V never grows


def test_advance_reset_and_bad_input():
    ctrl = KanayamaController()
    ctrl.reset()
    ctrl.advance(0.01)
    with pytest.raises(ControllerError, match="dtau"):
        ctrl.advance(-1.0)
    with pytest.raises(ControllerError, match=r"^q must be finite"):
        ctrl.compute(np.array([0.0, math.nan, 0.0]), Circle().sample(0.0))
    for name, kw in [("kx", {"kx": 0.0}), ("ky", {"ky": -1.0}), ("ktheta", {"ktheta": math.nan})]:
        with pytest.raises(ControllerError, match=rf"^{name}\b"):
            KanayamaParams(**kw)


def test_batch_of_different_robots_converges_with_monotone_lyapunov_functions():
    """Three robots of one batch (own gains, circles with v_r > 0, starts), RK4 through the batch:
    each V never increases, and a robot has the same bits alone and in its lane."""
    params = [KanayamaParams(), KanayamaParams(1.5, 3.0, 2.5), KanayamaParams(0.7, 6.0, 3.0)]
    refs = [Circle(1.0, 0.3, (0.0, 0.0), 0.0), Circle(0.7, 0.25, (1.0, -0.5), 1.0),
            Circle(1.4, 0.35, (-0.3, 0.2), 2.0)]  # fmt: skip
    q0 = np.array([[0.8, 1.4, -0.5], [-0.4, 1.6, 0.6], [2.5, -0.9, 0.4]])
    batch = KanayamaBatch(params)
    rb = ReferenceBatch(refs)
    n, dt = 3, 0.01
    out, status, active = np.zeros((n, N_CMD)), np.zeros(n, np.int32), np.ones(n, bool)

    def f(t, q):
        batch.compute(q, rb.sample(np.full(n, t)), active, out, status)
        w, v = out[:, 0], out[:, 1]
        return np.c_[w, v * np.cos(q[:, 0]), v * np.sin(q[:, 0])], out.copy()

    q = q0.copy()
    V, rows = [], []
    for k in range(2001):
        t = k * dt
        k1, o = f(t, q)
        V.append([lyapunov(q[i], refs[i].sample(t), params[i]) for i in range(n)])
        rows.append(o)
        k2, _ = f(t + dt / 2, q + dt / 2 * k1)
        k3, _ = f(t + dt / 2, q + dt / 2 * k2)
        k4, _ = f(t + dt, q + dt * k3)
        q = q + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    V = np.array(V)
    assert np.all(V[0] > 0.05)
    assert np.all(np.diff(V, axis=0) <= 1e-12)
    assert np.all(V[-1] < 1e-3 * V[0])
    # the same robot alone (single-robot API) at the first ticks' poses gives the same bits
    single = KanayamaController(params[1])
    qs = q0.copy()
    for k in range(5):
        cmd = single.compute(qs[1], refs[1].sample(k * dt))
        row = np.r_[cmd.omega, cmd.v_x, cmd.Omega, cmd.q_tilde, cmd.z, cmd.x_d, cmd.xi, cmd.z_s,
                    cmd.z_s_dot, cmd.phi, cmd.cross]  # fmt: skip
        batch.compute(qs, rb.sample(np.full(n, k * dt)), active, out, status)
        assert np.array_equal(out[1].view(np.int64), row.view(np.int64))
        qs = qs + 0.01 * np.random.default_rng(k).normal(size=(n, 3))


def test_batch_inactive_robots_and_bad_input():
    batch = KanayamaBatch([KanayamaParams(), KanayamaParams(kx=10.0)])
    assert isinstance(batch, KinematicLawBatch)
    rb = ReferenceBatch([Circle()] * 2)
    ref = rb.sample(np.zeros(2))
    q = np.array([[0.0, 1.0, 0.0], [np.nan, 0.0, 0.0]])
    out, status = np.full((2, N_CMD), 5.0), np.full(2, 4, np.int32)
    batch.compute(q, ref, np.array([True, False]), out, status)
    assert np.all(out[1] == 5.0) and status.tolist() == [0, 4]
    with pytest.raises(ControllerError, match=r"^robot 1: q must be finite"):
        batch.compute(q, ref, np.ones(2, bool), out, status)
    with pytest.raises(ControllerError, match=r"^robot 0: dtau must be finite"):
        batch.advance(np.array([-1.0, 0.0]), np.ones(2, bool))
    batch.advance(np.array([0.01, math.nan]), np.array([True, False]))
    # a command that overflows is a status, with today's runner message
    q = np.array([[0.0, 1.0, 0.0], [0.0, 1.2e308, 0.0]])
    batch.compute(q, ref, np.ones(2, bool), out, status)
    assert status.tolist() == [0, STATUS_NONFINITE_COMMAND]
    assert batch.describe(int(status[1]), 1).startswith("the kinematic law gave [")


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ([], r"^params must hold at least one KanayamaParams$"),
        ([1], r"^params must be KanayamaParams, got int$"),
        ([KanayamaParams(), "x"], r"^params\[1\] must be KanayamaParams, got str$"),
    ],
)
def test_a_batch_refuses_bad_parameters_naming_the_element(params: list, message: str) -> None:
    with pytest.raises(ControllerError, match=message):
        KanayamaBatch(params)


@pytest.mark.parametrize(
    ("value", "message"),
    [
        (-1.0, r"^ky must be > 0, got -1\.0$"),
        (math.inf, r"^ky must be finite"),
        ("a", r"^ky must be a number"),
    ],
)
def test_gains_are_checked_as_every_law_checks_its_parameters(value: object, message: str) -> None:
    with pytest.raises(ControllerError, match=message):
        KanayamaParams(ky=value)  # type: ignore[arg-type]
