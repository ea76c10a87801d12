"""Issue 19: the torque layer's limit cycle at low yaw rates, and the figure that holds it down.

The mechanism (docs/torque_layer.md, "Chatter at low yaw rates"): with the Coulomb compensation
fed the measured yaw rate, the layer's yaw moment rises with omega at omega = 0 by
mu_hat a m g a / v_eps, more than the loop's damping I k_omega + k_r / eps plus what the contact
resists with, so the loop is negatively damped there and limit-cycles. At the filtered command
(``coulomb_at_reference = true``, the default) the measured omega enters only through the damping
terms.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ssmr_mj.controllers.backstepping import BacksteppingParams, BacksteppingTorque
from ssmr_mj.metrics import torque_chatter
from ssmr_mj.runner import run_batch
from ssmr_mj.scenario import Scenario, load_scenario, with_overrides

GEO = {"a": 0.075, "b": 0.075, "c": 0.125, "r": 0.0625, "m": 14.0, "I": 0.177, "g": 9.81}
GAINS = {"k_omega": 40.0, "k_v": 40.0, "filter_bandwidth": 150.0}
#: the issue's target on the figure [N m per 10 ms sample], and the launch it leaves out [s]
TARGET, LAUNCH_S = 0.03, 6.0


def _yaw_moment(at_reference: bool, omega: float, mu: float) -> float:
    """The layer's requested yaw moment u_0 = (c/r)(tau_R - tau_L) [N m] at a measured omega
    [rad/s], the filter settled at the command omega_d = 0 (v_x = v_xd = 0.3 m/s)."""
    g = GEO
    p = dataclasses.replace(
        BacksteppingParams(), **GAINS, mu_nom=mu, coulomb_at_reference=at_reference
    )
    layer = BacksteppingTorque(p, g["m"], g["I"], g["c"], g["r"], 1e3, a=g["a"], b=g["b"], g=g["g"])
    layer.reset(eta_ref=np.array([0.0, 0.3]))
    out = layer.torques(np.array([omega, 0.3, 0.0]), np.array([0.0, 0.3]), 1e-3)
    return g["c"] / g["r"] * (out.tau_R_request - out.tau_L_request)


@pytest.mark.parametrize("mu", [0.4, 1.0])
def test_the_layer_damps_the_measured_yaw_rate_only_at_the_reference(mu: float) -> None:
    g = GEO
    h = 1e-5  # [rad/s], well inside the Coulomb band v_eps / a = 0.13 rad/s
    damping = (
        g["I"] * GAINS["k_omega"] + BacksteppingParams().k_r_omega / BacksteppingParams().eps_omega
    )
    slope_ref = (_yaw_moment(True, h, mu) - _yaw_moment(True, -h, mu)) / (2 * h)
    slope_meas = (_yaw_moment(False, h, mu) - _yaw_moment(False, -h, mu)) / (2 * h)
    # at the reference: exactly the loop's damping (the Coulomb term does not see omega)
    assert slope_ref == pytest.approx(-damping, rel=1e-6)
    # at the measurement: the compensation adds mu a m g a / v_eps of positive feedback
    coulomb = mu * g["a"] * g["m"] * g["g"] * g["a"] / BacksteppingParams().v_eps
    assert slope_meas == pytest.approx(coulomb - damping, rel=1e-4)
    # MuJoCo's contact resists with ~40 N m s/rad (studies/torque_chatter.py): the measured
    # variant is negatively damped at mu 1 and damped at mu 0.4, as the runs show
    assert (coulomb - damping > 40.0) == (mu == 1.0)


def test_the_fix_is_the_default() -> None:
    """The compensation at the command is the layer's default and every built-in scenario's that
    runs backstepping (none sets it); the measured variant is kept for comparisons. (It was
    opt-in while one start pose converged worse with it: that was the heading error's wrap,
    tests/test_heading_wrap.py.)"""
    assert BacksteppingParams().coulomb_at_reference is True
    for name in ("figure-eight", "varying-mu", "friction-patch", "split-mu", "checkerboard"):
        assert load_scenario(name).torque_layer.backstepping.coulomb_at_reference is True, name


def test_varying_mu_torque_chatter_below_the_target() -> None:
    """varying-mu on MuJoCo (mu 1, 0.4, 0.7) with the default ``coulomb_at_reference = true``
    (set explicitly), and the measured variant (``false``) as the negative control: the figure
    after the launch is below the target, the measured variant's limit cycle is not, and the fix
    costs no tracking, saturation or ICR."""
    base = with_overrides(load_scenario("varying-mu"), record=False)

    def layer(at_reference: bool) -> Scenario:
        bs = dataclasses.replace(base.torque_layer.backstepping, coulomb_at_reference=at_reference)
        return dataclasses.replace(
            base, torque_layer=dataclasses.replace(base.torque_layer, backstepping=bs)
        )

    new_r, old_r = run_batch([layer(True), layer(False)])
    assert not new_r.diverged and not old_r.diverged
    figs = []
    for r in (new_r, old_r):
        t, tau = r.log["t"], r.log["torque"]
        after = t >= LAUNCH_S
        ch = torque_chatter(t[after], tau[after])
        assert ch is not None
        figs.append(ch[0])
        # the metric is this function over the whole run
        assert r.metrics["tau_chatter"] == pytest.approx(torque_chatter(t, tau)[0], rel=1e-12)
    assert figs[0] <= TARGET, f"varying-mu's torques chatter: {figs[0]:.4f} N m > {TARGET}"
    assert figs[1] > 3 * TARGET, "the measured variant's limit cycle is gone: a vacuous control"
    assert new_r.metrics["tau_chatter"] <= 0.05  # the launch's yaw reversal at mu 1
    m_new, m_old = new_r.metrics, old_r.metrics
    assert m_new["err_pos_rms_steady"] <= 1.05 * m_old["err_pos_rms_steady"]
    assert m_new["saturation_fraction"] <= m_old["saturation_fraction"]
    assert m_new["icr_violation_fraction"] == 0.0
    assert m_new["omega_track_rms"] < m_old["omega_track_rms"]


def test_the_study_finds_each_window_above_the_target_with_its_reversals() -> None:
    """studies/torque_chatter.py's experiment 6 lists the distinct windows above the target, with
    the reversals of the yaw rate inside: on a made-up log with known flips, and agreeing with
    ``torque_chatter`` on the worst one."""
    import importlib.util
    import sys
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "studies" / "torque_chatter.py"
    spec = importlib.util.spec_from_file_location("_torque_chatter_study", path)
    study = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = study
    spec.loader.exec_module(study)

    t = np.round(np.arange(0, 1001) * 0.01, 10)  # 10 s at 10 ms
    omega = np.full_like(t, 0.2)
    omega[(t >= 3.0) & (t < 3.5)] = -0.2  # two reversals half a second apart,
    omega[t >= 7.0] = -0.2  # one alone,
    omega[(t >= 8.2) & (t < 8.5)] = 0.2  # and two more
    amp = np.where(t < 6.0, 1.5, 1.0)  # each reversal flips the torque by 3 N m, from 6 s by 2
    tau_l = -amp * np.sign(omega)
    log = {
        "t": t,
        "torque": np.stack([tau_l, -tau_l], axis=1),
        "eta": np.stack([omega, np.full_like(t, 0.3), np.zeros_like(t)], axis=1),
        "s": np.ones_like(t),
        "Omega": np.ones_like(t),
    }
    rows = study.peaks(log, 0.03)
    assert [r["omega_reversals"] for r in rows] == [2, 2]  # the lone flip (0.02 N m) is not one
    assert rows[0]["figure"] == pytest.approx(0.06) and 2.5 <= rows[0]["t0"] < 3.0
    assert rows[1]["figure"] == pytest.approx(0.04) and 7.5 <= rows[1]["t0"] < 8.2
    assert all(r["vx_reversals"] == 0 for r in rows)
    assert torque_chatter(t, log["torque"])[0] == pytest.approx(rows[0]["figure"])
    assert study.reversals(np.array([1.0, 0.0, -1.0, np.nan, 2.0])) == 2
