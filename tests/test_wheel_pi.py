"""The wheel-speed PI baseline on the reduced model (11)-(12) (no longitudinal slip there), for one
robot and for batches of robots with different gains."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ssmr_mj.controllers.errors import ControllerError
from ssmr_mj.controllers.laws import DIAG, N_DIAG, TorqueLayerBatch
from ssmr_mj.controllers.wheel_pi import ROW, WheelPIBatch, WheelPIParams, WheelSpeedPI
from ssmr_mj.ideal import ReducedDynamics, ReducedParams

GEO = {"a": 0.075, "b": 0.075, "c": 0.125, "r": 0.0625, "m": 14.0, "I": 0.1, "g": 9.81}
DT = 1e-3


def run(pi: WheelSpeedPI, plant: ReducedDynamics, command, duration: float):
    eta = np.zeros(3)
    log = {k: [] for k in ("t", "w", "target", "tau", "req", "sat")}
    for k in range(round(duration / DT)):
        t = k * DT
        eta_d = np.asarray(command(t), dtype=float)
        w = plant.wheel_speeds(eta)
        out = pi.torques(eta, eta_d, DT, w)
        log["t"].append(t)
        log["w"].append([0.5 * (w[0] + w[1]), 0.5 * (w[2] + w[3])])
        log["target"].append(pi.targets(eta_d))
        log["tau"].append((out.tau_L, out.tau_R))
        log["req"].append((out.tau_L_request, out.tau_R_request))
        log["sat"].append(out.saturated)
        eta = plant.step(eta, out.tau_L, out.tau_R, DT, substeps=1)
    return {k: np.array(v) for k, v in log.items()}


def test_targets_are_the_no_skid_wheel_speeds():
    pi = WheelSpeedPI(WheelPIParams(), GEO["c"], GEO["r"], 8.0)
    rng = np.random.default_rng(2)
    for _ in range(20):
        eta_d = rng.uniform(-1, 1, 2)
        w_l, w_r = pi.targets(eta_d)
        # inverse: v = r (w_L + w_R) / 2, omega = r (w_R - w_L) / (2 c)
        assert GEO["r"] * (w_l + w_r) / 2 == pytest.approx(eta_d[1])
        assert GEO["r"] * (w_r - w_l) / (2 * GEO["c"]) == pytest.approx(eta_d[0])


def steps(t: float) -> np.ndarray:
    if t < 0.8:
        return np.array([0.0, 0.4])
    return np.array([0.8, 0.2])  # a skid turn: the Coulomb moment must be overcome


def test_pi_tracks_wheel_speed_steps_and_integral_removes_the_offset():
    plant = ReducedDynamics(ReducedParams(**GEO, mu=(0.6, 0.8, 0.7, 0.65), f_roll=(0.02,) * 4))
    log = run(WheelSpeedPI(WheelPIParams(), GEO["c"], GEO["r"], 8.0), plant, steps, 1.6)
    t, w, target = log["t"], log["w"], log["target"]
    for t_end in (0.8, 1.6):  # settled at the end of each step
        window = (t > t_end - 0.1) & (t < t_end)
        err = np.abs(w[window] - target[window])
        assert np.all(err < 0.01 * np.max(np.abs(target[window]))), err.max()
    assert not np.any(log["sat"])
    # proportional only: a clear steady offset against the same resistance (the test can tell)
    p_only = WheelSpeedPI(WheelPIParams(ki=0.0), GEO["c"], GEO["r"], 8.0)
    log_p = run(p_only, plant, steps, 1.6)
    last = log_p["t"] > 1.5
    assert np.max(np.abs(log_p["w"][last] - log_p["target"][last])) > 0.5


def test_saturation_bounds_and_anti_windup_overshoot():
    tmax = 0.6
    plant = ReducedDynamics(ReducedParams(**GEO, f_roll=(0.03,) * 4))

    def overshoot(anti_windup: bool) -> float:
        pi = WheelSpeedPI(WheelPIParams(anti_windup=anti_windup), GEO["c"], GEO["r"], tmax)
        log = run(pi, plant, lambda t: np.array([0.0, 1.0]), 2.0)
        tau, req, sat = log["tau"], log["req"], log["sat"]
        assert np.all(np.abs(tau) <= tmax + 1e-12)
        np.testing.assert_array_equal(sat, np.max(np.abs(req), axis=1) > tmax)
        np.testing.assert_array_equal(tau[~sat], req[~sat])
        assert sat[:200].all()  # long saturation at the start
        target = log["target"][-1]
        if anti_windup:  # it gets there (the wound-up variant is still swinging at 2 s)
            assert np.all(np.abs(log["w"][-1] - target) < 0.01 * np.abs(target))
        return float(np.max(log["w"][:, 0]) / target[0] - 1.0)

    ov = overshoot(True)
    ov_windup = overshoot(False)
    assert ov < 0.025, ov  # measured 1.7 %
    assert ov_windup > 3.0 * max(ov, 0.01), (ov, ov_windup)


def test_same_inputs_give_bit_identical_results():
    plant = ReducedDynamics(ReducedParams(**GEO))
    a, b = (
        run(WheelSpeedPI(WheelPIParams(), GEO["c"], GEO["r"], 8.0), plant, steps, 0.2) for _ in "ab"
    )
    assert np.array_equal(a["tau"], b["tau"])


@pytest.mark.parametrize(
    ("field", "value"), [("kp", 0.0), ("kp", np.nan), ("ki", -1.0), ("ki", np.inf)]
)
def test_bad_params_name_the_field(field, value):
    with pytest.raises(ControllerError, match=field):
        WheelPIParams(**{field: value})


def test_bad_anti_windup_flag_is_refused():
    with pytest.raises(ControllerError, match="anti_windup"):
        dataclasses.replace(WheelPIParams(), anti_windup="yes")


@pytest.mark.parametrize("name", ["c", "r", "tau_side_max"])
@pytest.mark.parametrize("value", [0.0, -1.0, np.nan])
def test_bad_constructor_values_name_the_argument(name, value):
    kw = {"c": 0.125, "r": 0.0625, "tau_side_max": 8.0, name: value}
    with pytest.raises(ControllerError, match=rf"^{name}\b"):
        WheelSpeedPI(WheelPIParams(), **kw)


@pytest.mark.parametrize(
    ("kw", "name"),
    [
        ({"wheel_speed": np.zeros(2)}, "wheel_speed"),
        ({"wheel_speed": [0, 0, np.nan, 0]}, "wheel_speed"),
        ({"eta_d": [np.nan, 0]}, "eta_d"),
        ({"eta": [0, 0, np.inf]}, "eta"),
        ({"dt": -1e-3}, "dt"),
    ],
)
def test_bad_call_arguments_name_the_argument(kw, name):
    pi = WheelSpeedPI(WheelPIParams(), 0.125, 0.0625, 8.0)
    args = {"eta": np.zeros(3), "eta_d": np.zeros(2), "dt": DT, "wheel_speed": np.zeros(4), **kw}
    with pytest.raises(ControllerError, match=rf"^{name}\b"):
        pi.torques(**args)


def run_batch(params, plants, commands, duration, tsm):
    """N PIs in one batch (bound step), robot i on plants[i] with commands[i]; logs per robot."""
    n = len(params)
    pi = WheelPIBatch(params, GEO["c"], GEO["r"], tsm)
    eta, w = np.zeros((n, 3)), np.zeros((n, 4))
    cmd, tau, sat = np.zeros((n, 2)), np.zeros((n, 2)), np.zeros(n, bool)
    step = pi.bind(eta, w, cmd, np.zeros((n, 2)), DT, np.ones(n, bool), tau, sat)
    logs = [{k: [] for k in ("w", "target", "tau", "req", "sat", "est")} for _ in range(n)]
    for k in range(round(duration / DT)):
        cmd[:] = [c(k * DT) for c in commands]
        w[:] = [p.wheel_speeds(e) for p, e in zip(plants, eta, strict=True)]
        step()
        for i, log in enumerate(logs):
            log["w"].append([0.5 * (w[i, 0] + w[i, 1]), 0.5 * (w[i, 2] + w[i, 3])])
            log["target"].append(
                [(cmd[i, 1] - GEO["c"] * cmd[i, 0]) / GEO["r"],
                 (cmd[i, 1] + GEO["c"] * cmd[i, 0]) / GEO["r"]]
            )  # fmt: skip
            log["tau"].append(tau[i].copy())
            log["req"].append(pi.diag[i, [DIAG["tau_L_request"], DIAG["tau_R_request"]]])
            log["sat"].append(bool(sat[i]))
            log["est"].append(pi.diag[i, DIAG["estimate"]].copy())
        for i in range(n):
            eta[i] = plants[i].step(eta[i], tau[i, 0], tau[i, 1], DT, substeps=1)
    return [{k: np.array(v) for k, v in log.items()} for log in logs]


def test_batch_tracks_and_saturates_each_robot_by_its_own_gains():
    """Three PIs of one batch, each with its own gains and plant: the request is kp err + integral
    at every step (each robot's own kp), and every robot's wheel speeds settle (integral action)."""
    params = [WheelPIParams(), WheelPIParams(kp=0.8, ki=8.0), WheelPIParams(kp=0.5, ki=5.0)]
    plants = [
        ReducedDynamics(ReducedParams(**GEO, mu=(0.6, 0.8, 0.7, 0.65), f_roll=(0.02,) * 4)),
        ReducedDynamics(ReducedParams(**GEO, mu=(0.9, 0.9, 0.5, 0.5), f_roll=(0.01,) * 4)),
        ReducedDynamics(ReducedParams(**GEO, f_roll=(0.03,) * 4)),
    ]
    tsm = 8.0
    commands = [steps, lambda t: 0.5 * steps(t), lambda t: steps(t) + np.array([-0.2, 0.1])]
    logs = run_batch(params, plants, commands, 1.6, tsm)
    for p, log in zip(params, logs, strict=True):
        tau, req, sat = log["tau"], log["req"], log["sat"]
        assert np.all(np.abs(tau) <= tsm + 1e-12)
        np.testing.assert_array_equal(sat, np.max(np.abs(req), axis=1) > tsm)
        np.testing.assert_array_equal(tau[~sat], req[~sat])
        err = log["target"] - log["w"]
        np.testing.assert_allclose(req, p.kp * err + log["est"], rtol=1e-12, atol=1e-12)
        window = np.arange(len(err)) * DT > 1.5
        assert np.all(np.abs(err[window]) < 0.01 * np.abs(log["target"][window]).max())


@pytest.mark.parametrize("order", [(0, 1, 2), (2, 0, 1)])
def test_a_robot_has_the_same_bits_alone_and_at_any_position_of_a_mixed_batch(order):
    params = [
        WheelPIParams(),
        WheelPIParams(kp=0.8, ki=8.0, anti_windup=False),
        WheelPIParams(kp=0.3, ki=0.0),
    ]
    plant_kw = [{"f_roll": (0.03,) * 4}, {"mu": (0.9, 0.9, 0.5, 0.5)}, {}]
    commands = [steps, lambda t: 0.5 * steps(t), lambda t: steps(t) + np.array([-0.2, 0.1])]
    tsm = 0.6  # saturates at the start
    logs = run_batch(
        [params[j] for j in order],
        [ReducedDynamics(ReducedParams(**GEO, **plant_kw[j])) for j in order],
        [commands[j] for j in order],
        0.5,
        tsm,
    )
    for pos, j in enumerate(order):
        pi = WheelSpeedPI(params[j], GEO["c"], GEO["r"], tsm)
        plant = ReducedDynamics(ReducedParams(**GEO, **plant_kw[j]))
        eta = np.zeros(3)
        for k in range(500):
            o = pi.torques(eta, commands[j](k * DT), DT, plant.wheel_speeds(eta))
            got = logs[pos]
            row = [*got["tau"][k], got["sat"][k], *got["req"][k], *got["est"][k]]
            assert row == [o.tau_L, o.tau_R, o.saturated, o.tau_L_request, o.tau_R_request,
                           *o.estimate], (pos, k)  # fmt: skip
            eta = plant.step(eta, o.tau_L, o.tau_R, DT, substeps=1)
        assert 0 < got["sat"].sum() < 500


def test_inactive_robots_are_untouched():
    pi = WheelPIBatch([WheelPIParams(), WheelPIParams(ki=9.0)], 0.125, 0.0625, 8.0)
    assert isinstance(pi, TorqueLayerBatch) and pi.needs_wheel_speed
    eta, w = np.zeros((2, 3)), np.ones((2, 4))
    cmd, tau, sat = np.full((2, 2), 0.3), np.full((2, 2), 5.0), np.zeros(2, bool)
    active = np.array([True, False])
    for _ in range(20):
        pi.step(eta, w, cmd, np.zeros((2, 2)), DT, active, tau, sat)
    assert tau[1].tolist() == [5.0, 5.0] and pi.state[1].tolist() == [0.0, 0.0]
    assert np.all(np.isnan(pi.diag[1])) and np.all(pi.state[0] != 0.0)
    with pytest.raises(ControllerError, match="wheel_speed"):
        pi.step(eta, None, cmd, np.zeros((2, 2)), DT, active, tau, sat)
    with pytest.raises(ControllerError, match=r"^wheel_speed"):
        pi.bind(eta, np.ones((2, 3)), cmd, np.zeros((2, 2)), DT, active, tau, sat)


def test_the_named_row_is_the_packed_columns():
    """The kernel's record (ROW) and the float views state, prm, diag are one memory: the gains
    and the effective geometry land in their named fields, and a step integrates
    x_S = dt ki (w_S* - w_S) into the named integral that ``state`` shows."""
    params = [WheelPIParams(kp=0.3, ki=2.0, wheel_separation_multiplier=1.5), WheelPIParams()]
    pi = WheelPIBatch(params, GEO["c"], GEO["r"], 8.0)
    rows = pi._rows
    assert rows.dtype == ROW and rows.shape == (2,)
    assert ROW.itemsize == 8 * (pi.state.shape[1] + pi.prm.shape[1] + N_DIAG)
    assert (rows["kp"][0], rows["ki"][0], rows["freeze"][0]) == (0.3, 2.0, 1.0)
    assert rows["c"][0] == 1.5 * GEO["c"] and rows["c"][1] == GEO["c"]
    assert rows["r_l"][1] == rows["r_r"][1] == GEO["r"] and rows["tau_side_max"][0] == 8.0
    cmd = np.array([[0.5, 0.4]] * 2)
    w = np.array([[1.0, 2.0, 3.0, 4.0]] * 2)
    tau, sat = np.zeros((2, 2)), np.zeros(2, dtype=bool)
    pi.step(np.zeros((2, 3)), w, cmd, np.zeros((2, 2)), DT, np.ones(2, dtype=bool), tau, sat)
    assert np.array_equal(rows["diag"], pi.diag, equal_nan=True)
    assert np.array_equal(rows["integral"], pi.state)
    c = 1.5 * GEO["c"]
    target_l = (0.4 - c * 0.5) / GEO["r"]
    assert rows["integral"][0, 0] == DT * 2.0 * (target_l - 1.5)
