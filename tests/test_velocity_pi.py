"""The velocity PI (the stability study's device): the PI law on body velocities, its limit and
anti-windup, one robot against a batch, and the protocol of the torque layers."""

from __future__ import annotations

import numpy as np
import pytest

from ssmr_mj.controllers.errors import ControllerError
from ssmr_mj.controllers.laws import DIAG, N_DIAG, TorqueLayerBatch
from ssmr_mj.controllers.velocity_pi import ROW, VelocityPI, VelocityPIBatch, VelocityPIParams
from ssmr_mj.ideal import ReducedDynamics, ReducedParams

GEO = {"a": 0.075, "b": 0.075, "c": 0.125, "r": 0.0625, "m": 14.0, "I": 0.1}


def _law(g: VelocityPIParams, side_max: float, dt: float, commands, measured):
    """The PI written out in Python floats: e_v, e_w, the two sums, clip, hold while limited."""
    i_v = i_w = 0.0
    out = []
    for (od, vd), (w, v) in zip(commands, measured, strict=True):
        e_v, e_w = vd - v, od - w
        s = g.kp_v * e_v + g.ki_v * i_v
        d = g.kp_w * e_w + g.ki_w * i_w
        tl, tr = 0.5 * (s - d), 0.5 * (s + d)
        sat = max(abs(tl), abs(tr)) > side_max
        if not sat:
            i_v += e_v * dt
            i_w += e_w * dt
        out.append((min(max(tl, -side_max), side_max), min(max(tr, -side_max), side_max), sat))
    return out, (i_v, i_w)


def test_the_kernel_is_the_pi_law_bit_for_bit():
    rng = np.random.default_rng(3)
    g = VelocityPIParams(kp_v=10.0, ki_v=5.0, kp_w=2.0, ki_w=1.0)
    n = 400
    commands = rng.normal(0.0, [1.0, 0.4], (n, 2))
    measured = rng.normal(0.0, [1.0, 0.4], (n, 2))
    measured[100:150] += 50.0  # far off: limited, integrals held
    want, (i_v, i_w) = _law(g, 8.0, 0.01, commands.tolist(), measured.tolist())
    pi = VelocityPI(g, side_max=8.0, dt=0.01)
    got = [pi(*c, *m) for c, m in zip(commands.tolist(), measured.tolist(), strict=True)]
    assert got == want
    assert any(s for *_, s in got) and not all(s for *_, s in got)
    assert (pi.int_v, pi.int_w) == (i_v, i_w)


def test_small_errors_are_the_pi_and_large_ones_are_clipped_with_the_integrals_held():
    g = VelocityPIParams(kp_v=10.0, ki_v=5.0, kp_w=2.0, ki_w=1.0)
    pi = VelocityPI(g, side_max=8.0, dt=0.01)
    tl, tr, sat = pi(0.1, 0.2, 0.0, 0.0)
    assert not sat
    assert tl + tr == pytest.approx(10.0 * 0.2) and tr - tl == pytest.approx(2.0 * 0.1)
    assert pi.int_v == pytest.approx(0.002) and pi.int_w == pytest.approx(0.001)
    iv, iw = pi.int_v, pi.int_w
    for _ in range(100):
        tl, tr, sat = pi(50.0, 10.0, 0.0, 0.0)
        assert sat and max(abs(tl), abs(tr)) == 8.0
    assert (pi.int_v, pi.int_w) == (iv, iw)


def test_it_holds_a_steady_circle_on_the_reduced_model():
    """On the paper's model (11)-(12) with Coulomb friction the integrals remove the steady error:
    the robot drives the commanded (omega, v_x) to 1e-6 within 3 s (2e-7 measured; the error
    shrinks about 6x every 0.5 s from 1 s on, to 1e-14 at 8 s)."""
    plant = ReducedDynamics(ReducedParams(**GEO, mu=(0.6, 0.8, 0.7, 0.65), f_roll=(0.02,) * 4))
    dt = 1e-3
    pi = VelocityPI(VelocityPIParams(), side_max=8.0, dt=dt)
    eta = np.zeros(3)
    for _ in range(3000):
        tl, tr, _sat = pi(0.8, 0.3, eta[0], eta[1])
        eta = plant.step(eta, tl, tr, dt)
    assert abs(eta[0] - 0.8) < 1e-6 and abs(eta[1] - 0.3) < 1e-6


def test_a_batch_is_its_robots_alone_and_a_torque_layer():
    gains = [VelocityPIParams(), VelocityPIParams(kp_v=30.0, ki_w=10.0)]
    batch = VelocityPIBatch(gains, 8.0)
    assert isinstance(batch, TorqueLayerBatch) and not batch.needs_wheel_speed
    singles = [VelocityPI(g, 8.0, 0.002) for g in gains]
    rng = np.random.default_rng(0)
    tau, sat = np.zeros((2, 2)), np.zeros(2, dtype=bool)
    active = np.ones(2, dtype=bool)
    for _ in range(50):
        eta, cmd = rng.normal(size=(2, 3)), rng.normal(size=(2, 2))
        batch.step(eta, None, cmd, np.zeros((2, 2)), 0.002, active, tau, sat)
        for i, pi in enumerate(singles):
            assert pi(cmd[i, 0], cmd[i, 1], eta[i, 0], eta[i, 1]) == (*tau[i], sat[i])
    np.testing.assert_array_equal(batch.diag[:, DIAG["eta_ref"]], cmd)
    assert np.all(np.isnan(batch.diag[:, DIAG["mu_hat"]]))


@pytest.mark.parametrize("name", ["kp_v", "kp_w"])
def test_bad_gains_name_the_gain(name):
    with pytest.raises(ControllerError, match=rf"^{name} must be > 0"):
        VelocityPIParams(**{name: 0.0})
    with pytest.raises(ControllerError, match="params"):
        VelocityPIBatch([], 8.0)


def test_the_named_row_is_the_packed_columns():
    """The kernel's record (ROW) and the float views state, prm, diag are one memory: the gains
    land in their named fields, and an unsaturated step integrates the errors
    (I_v = e_v dt, I_w = e_w dt) into the named fields that ``state`` and the facade show."""
    g = VelocityPIParams(kp_v=10.0, ki_v=5.0, kp_w=2.0, ki_w=1.0)
    pi = VelocityPI(g, 8.0, 1e-3)
    rows = pi.batch._rows
    assert rows.dtype == ROW and ROW.itemsize == 8 * (2 + pi.batch.prm.shape[1] + N_DIAG)
    assert tuple(pi.batch.prm[0]) == (10.0, 5.0, 2.0, 1.0, 8.0)
    assert (rows["kp_v"][0], rows["ki_w"][0], rows["tau_side_max"][0]) == (10.0, 1.0, 8.0)
    assert pi(0.3, 0.2, 0.1, 0.05)[2] is False
    assert (pi.int_v, pi.int_w) == ((0.2 - 0.05) * 1e-3, (0.3 - 0.1) * 1e-3)  # e dt, bit for bit
    assert tuple(pi.batch.state[0]) == (rows["int_v"][0], rows["int_w"][0])
    assert np.array_equal(rows["diag"], pi.batch.diag, equal_nan=True)
