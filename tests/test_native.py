"""A control tick in one native call (``ssmr_mj.plant.native``): the same bits as step by step.

- every built-in scenario on the MuJoCo plant runs natively (its torque layer and friction
  estimate in the control callback) and gives the per-step path's log, loop state, torque
  layer state, friction estimate and MuJoCo state row bit for bit; so does the velocity PI, the
  third built-in layer, put in a batch's parts in place of the scenario's layer;
- a robot that fails inside a tick (a MuJoCo warning found by the callback, a MuJoCo error in
  the tick's call, a refused torque at the tick's start) stops at the same step with the same
  reason, samples and state row as step by step;
- the callback is a guest: it is installed around the call only, a callback of someone else's
  makes the loop step one step at a time (same bits), a callback replaced during the call is an
  error, not torques silently lost, and a MuJoCo step of another thread meanwhile is left alone;
- the mjData fields it reads are the ones it means (``data_offsets``).
"""

from __future__ import annotations

import ctypes
import dataclasses
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from ssmr_mj.batch import build_batch
from ssmr_mj.controllers.velocity_pi import VelocityPIBatch, VelocityPIParams
from ssmr_mj.errors import SimulationError
from ssmr_mj.loop import ClosedLoop
from ssmr_mj.model import RobotIds, load_model
from ssmr_mj.paths import default_scene
from ssmr_mj.plant import callback, native
from ssmr_mj.runlog import BatchLog
from ssmr_mj.scenario import load_scenario, with_overrides
from ssmr_mj.scenario.load import builtin_names

# native ticks need MuJoCo's libmujoco.so (Linux); there they must be available (tested below)
pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="libmujoco.so is Linux's")


def test_native_ticks_are_available_here() -> None:
    assert native.available(), native.unavailable_reason()


class _OnTick:
    """An observer that acts on the loop at one tick (a test's fault, written into the plant)."""

    def __init__(self, k: int, act) -> None:  # type: ignore[no-untyped-def]
        self.k, self.act = k, act

    def on_tick(self, loop: ClosedLoop, k: int) -> None:
        if k == self.k:
            self.act(loop)


def _run(sc, native_ticks: bool, observers=()) -> tuple[ClosedLoop, BatchLog]:  # type: ignore[no-untyped-def]
    bp = build_batch([sc])
    log = BatchLog(bp.n, bp.n_samples, len(bp.bodies))
    loop = ClosedLoop(bp, log, observers=observers, native=native_ticks)
    loop.reset()
    loop.run()
    return loop, log


def _same(a: tuple[ClosedLoop, BatchLog], b: tuple[ClosedLoop, BatchLog]) -> None:
    """Two runs gave the same bits: every logged signal, the loop's state, the torque layer's
    and the friction estimate's memory, the plant's state row, status and reasons."""
    (la, ga), (lb, gb) = a, b
    assert np.array_equal(ga.count, gb.count)
    for name, arr in ga.signals.items():
        assert arr.tobytes() == gb.signals[name].tobytes(), name
    sa, sb = la.state, lb.state
    assert sa.reason == sb.reason
    for name in ("steps", "tau", "s", "eta_d", "sat_steps", "rate_misses", "active"):
        assert getattr(sa, name).tobytes() == getattr(sb, name).tobytes(), name
    pa, pb = la.p.plant, lb.p.plant
    assert pa.batch.state.tobytes() == pb.batch.state.tobytes()
    assert pa.status.tolist() == pb.status.tolist() and pa.reasons == pb.reasons
    for name in ("q", "eta", "wheel_speed", "t"):
        assert getattr(pa, name).tobytes() == getattr(pb, name).tobytes(), name
    assert la.p.layer._ws.tobytes() == lb.p.layer._ws.tobytes()
    ea, eb = la.p.friction.measurement(), lb.p.friction.measurement()
    assert (ea is None) == (eb is None)
    if ea is not None:
        assert ea[0].tobytes() == eb[0].tobytes()
    assert la.side_torques.tobytes() == lb.side_torques.tobytes()


def _mujoco_scenarios() -> list[str]:
    return [n for n in builtin_names() if load_scenario(n).plant.kind == "mujoco"]


@pytest.mark.parametrize("name", _mujoco_scenarios())
def test_every_builtin_scenario_is_the_same_natively(name: str) -> None:
    sc = with_overrides(load_scenario(name), duration=1.5, record=False)
    a, b = _run(sc, True), _run(sc, False)
    assert a[0]._native is not None and b[0]._native is None
    _same(a, b)


def test_the_paper_run_uses_the_friction_estimate_in_the_callback() -> None:
    """The paper's scenario measures its friction estimate every physics step: the callback
    runs it (what the bit-identity above then checks)."""
    loop, _ = _run(with_overrides(load_scenario("figure-eight"), duration=0.1, record=False), True)
    assert loop._native.ctx[callback.C_EST] == 1
    assert loop._native.ctx[callback.C_KIND] == callback.LAYER_KINDS[type(loop.p.layer)._kernel]


def test_the_velocity_pi_is_the_same_natively() -> None:
    """The third built-in layer (the stability study's, not a scenario kind), put in a batch's
    parts in place of the scenario's layer."""
    sc = with_overrides(load_scenario("figure-eight"), duration=1.5, record=False)

    def run(native_ticks: bool) -> tuple[ClosedLoop, BatchLog]:
        bp = build_batch([sc])
        g = VelocityPIParams(kp_v=40.0, ki_v=20.0, kp_w=4.0, ki_w=2.0)
        bp = dataclasses.replace(bp, layer=VelocityPIBatch([g], 2.0 * bp.geometry.tau_max))
        log = BatchLog(bp.n, bp.n_samples, len(bp.bodies))
        loop = ClosedLoop(bp, log, native=native_ticks)
        loop.reset()
        loop.run()
        return loop, log

    a, b = run(True), run(False)
    assert a[0]._native is not None and a[0]._native.ctx[callback.C_KIND] == 3
    assert np.abs(a[1].signals["torque"]).max() > 0.1  # it drove the robot
    _same(a, b)


def test_a_run_that_cannot_go_native_says_none() -> None:
    """Two robots, or an observer of every physics step, take the per-step path."""
    sc = with_overrides(load_scenario("figure-eight"), duration=0.05, record=False)
    two = build_batch([sc, with_overrides(sc, seed=2)])
    loop = ClosedLoop(two, BatchLog(two.n, two.n_samples, len(two.bodies)))
    loop.reset()
    assert loop._native is None

    class Every:
        def on_physics_step(self, loop: ClosedLoop, k: int) -> None:
            pass

    one = build_batch([sc])
    loop = ClosedLoop(one, BatchLog(1, one.n_samples, len(one.bodies)), observers=[Every()])
    loop.reset()
    assert loop._native is None


# ---------------------------------------------------------------------------- failures


def _fault(k: int, act) -> list:  # type: ignore[no-untyped-def]
    return [_OnTick(k, act)]


def test_a_mujoco_warning_inside_a_tick_stops_the_robot_as_step_by_step() -> None:
    """A wild velocity written at a tick's start: MuJoCo warns inside the tick's call (bad qvel)
    and resets the data; the callback finds the warning at the next step."""
    sc = with_overrides(load_scenario("figure-eight"), duration=1.0, record=False)

    def wild(loop: ClosedLoop) -> None:
        loop.p.plant.batch.bind("qvel")[0, loop.p.plant.ids.root_dof] = 1e11

    a = _run(sc, True, _fault(30, wild))
    b = _run(sc, False, _fault(30, wild))
    assert a[0].state.reason[0] is not None and "BADQVEL" in a[0].state.reason[0]
    assert a[0]._native.ctx[callback.C_FAILED] == 1  # found by the callback
    _same(a, b)


def test_a_state_that_blows_up_inside_a_tick_stops_the_robot_as_step_by_step() -> None:
    """A large spin written at a tick's start: a few steps into the tick (not at its first)
    MuJoCo finds bad accelerations inside a step, resets the data and runs its forward pass
    (which calls the control callback once more, mid-step); the callback's after-step check at
    the next step finds the warning."""
    sc = with_overrides(load_scenario("figure-eight"), duration=1.0, record=False)

    def spin(loop: ClosedLoop) -> None:
        ids = loop.p.plant.ids
        loop.p.plant.batch.bind("qvel")[0, ids.root_dof + 5] = 1e5  # yaw rate [rad/s]

    a = _run(sc, True, _fault(30, spin))
    b = _run(sc, False, _fault(30, spin))
    _same(a, b)
    steps = int(a[0].state.steps[0])
    assert a[0].state.reason[0] is not None and "BADQACC" in a[0].state.reason[0]
    assert 31 < steps < 40, steps  # inside the tick that starts at step 30, not at its start
    assert a[0]._native.ctx[callback.C_FAILED] == 1  # found by the callback


def _small_arena_scene(tmp_path: Path) -> Path:
    """The default scene with an arena too small for a chassis in the floor (eight contacts),
    large enough for driving (four): sized on the installed MuJoCo."""
    full = load_model()
    ids = RobotIds.resolve(full)
    use = []
    for sunk in (False, True):
        d = mujoco.MjData(full)
        mujoco.mj_resetDataKeyframe(full, d, ids.home_key)
        for k in range(60):
            if sunk and k == 30:
                d.qpos[ids.root_qpos + 2] = 0.03
            mujoco.mj_step(full, d)
        use.append(int(d.maxuse_arena))
    spec = mujoco.MjSpec.from_file(str(default_scene()))
    spec.memory = (use[0] + use[1]) // 2 // 8 * 8
    out = tmp_path / "small_arena.xml"
    out.write_text(spec.to_xml())
    return out


def test_a_mujoco_error_in_a_ticks_call_stops_the_robot_as_step_by_step(tmp_path: Path) -> None:
    """The chassis sunk into the floor at a tick's start: MuJoCo raises (its arena overflows)
    inside the tick's call; the robot stops at that step with MuJoCo's message and the state row
    of before it."""
    scene = _small_arena_scene(tmp_path)
    base = with_overrides(load_scenario("figure-eight"), duration=1.0, record=False)
    sc = dataclasses.replace(base, plant=dataclasses.replace(base.plant, scene=str(scene)))

    def sink(loop: ClosedLoop) -> None:
        loop.p.plant.batch.bind("qpos")[0, loop.p.plant.ids.root_qpos + 2] = 0.03

    a = _run(sc, True, _fault(50, sink))
    b = _run(sc, False, _fault(50, sink))
    assert a[0].state.reason[0] is not None and "mj_stackAlloc" in a[0].state.reason[0]
    _same(a, b)


def test_a_refused_torque_at_a_ticks_start_stops_the_robot_as_step_by_step() -> None:
    """A non-finite coupling at a tick's start: the split refuses the first step's torques, the
    plant fails the robot, and the tick goes on step by step (the plant steps it no more)."""
    sc = with_overrides(load_scenario("figure-eight"), duration=1.0, record=False)

    def nan(loop: ClosedLoop) -> None:
        loop.state.cross[0] = np.nan

    a = _run(sc, True, _fault(40, nan))
    b = _run(sc, False, _fault(40, nan))
    assert a[0].state.reason[0] is not None and "side torques" in a[0].state.reason[0]
    _same(a, b)


# ---------------------------------------------------------------------------- a guest's manners


def _hook() -> ctypes.c_void_p:
    return callback.HOOK  # type: ignore[return-value]


def test_the_callback_is_installed_around_the_call_only() -> None:
    sc = with_overrides(load_scenario("figure-eight"), duration=0.2, record=False)
    seen = []

    class During:
        def on_tick(self, loop: ClosedLoop, k: int) -> None:
            seen.append(_hook().value)

    loop, _ = _run(sc, True, [During()])
    assert loop._native is not None
    assert seen and not any(seen)  # between ticks nothing is installed
    assert not _hook().value and callback.SLOT[0] == 0


def test_someone_elses_callback_makes_the_loop_step_one_step_at_a_time() -> None:
    """With a control callback of someone else's installed, the loop does not replace it: it
    steps the ticks one step at a time (the same bits), and that callback ran every step."""
    sc = with_overrides(load_scenario("figure-eight"), duration=0.3, record=False)
    calls = []
    theirs = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)(lambda m, d: calls.append(1))
    mujoco.set_mjcb_control(theirs)
    try:
        a = _run(sc, True)
    finally:
        mujoco.set_mjcb_control(None)
    b = _run(sc, False)
    assert a[0]._native is not None
    _same(a, b)
    assert len(calls) >= a[0].state.steps[0]  # theirs ran at every step (and at the reset)


def test_a_callback_replaced_during_the_call_is_an_error() -> None:
    sc = with_overrides(load_scenario("figure-eight"), duration=0.2, record=False)
    bp = build_batch([sc])
    loop = ClosedLoop(bp, BatchLog(1, bp.n_samples, len(bp.bodies)))
    loop.reset()
    raw = bp.plant._raw_step

    def replaced(ids, nstep, stage):  # type: ignore[no-untyped-def]
        _hook().value = None  # as another thread's mujoco.set_mjcb_control(None) would
        return raw(ids, nstep, stage)

    with pytest.raises(SimulationError, match="ran 0 times in 10 steps"):
        loop._native.run(replaced, 10, int(mujoco.mjtStage.mjSTAGE_VEL))
    assert not _hook().value and callback.SLOT[0] == 0


def test_the_callback_leaves_other_threads_steps_alone() -> None:
    """Armed for one thread, the callback does nothing in a step of another (its count of
    calls does not move, the other data's controls are untouched)."""
    sc = with_overrides(load_scenario("figure-eight"), duration=0.05, record=False)
    bp = build_batch([sc])
    loop = ClosedLoop(bp, BatchLog(1, bp.n_samples, len(bp.bodies)))
    loop.reset()
    nt = loop._native
    m = load_model()
    d = mujoco.MjData(m)
    d.ctrl[:] = 0.25
    nt.ctx[callback.C_CALLS] = 0
    nt.ctx[callback.C_THREAD] = 1  # no thread's id
    callback.SLOT[0] = nt.ctx.ctypes.data
    _hook().value = callback.compiled()[1]
    try:
        for _ in range(5):
            mujoco.mj_step(m, d)
    finally:
        _hook().value = None
        callback.SLOT[0] = 0
    assert nt.ctx[callback.C_CALLS] == 0 and d.ctrl.tolist() == [0.25] * m.nu


def test_the_mjdata_fields_read_are_the_ones_meant() -> None:
    """The words found hold this MjData's xmat and sensordata pointers, and the warning counters
    sit where MuJoCo counts them (a warning raised shows there)."""
    m = load_model()
    xmat_w, sens_w, warn_b = callback.data_offsets(m)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    word = lambda k: ctypes.c_uint64.from_address(d._address + 8 * k).value  # noqa: E731
    assert word(xmat_w) == d.xmat.ctypes.data and word(sens_w) == d.sensordata.ctypes.data
    k = int(mujoco.mjtWarning.mjWARN_BADQVEL)
    d.qvel[0] = 1e11
    mujoco.mj_step(m, d)
    count = ctypes.c_int32.from_address(d._address + warn_b + 8 * k + 4).value
    assert count == d.warning[k].number == 1
