"""The closed loop of N robots, one control tick at a time, shaped as dm_control's
``Environment.step``: before the physics (the control tick), the tick's physics steps with the
torque layer, after them (the clock and failures at the next tick's start).

:meth:`ClosedLoop.step` is one tick (``rates.control_dt``, ``k_ctrl`` physics steps of dt, from
the MJCF; all robots share dt and the rates); :meth:`ClosedLoop.run` calls it until the run is
over, and a caller may call it tick by tick instead (the Gymnasium environment, ``ssmr_mj.gym``):

1. :meth:`ClosedLoop.control_tick`: each wheel's friction mu_i(t) from the schedules and the
   terrain under it; the friction estimate and the a_max that follows it
   (``ssmr_mj.limits.FrictionLimit``); the reference at each robot's scaled time tau; the
   kinematic law at the measured pose; the scaling factor s in (0, 1] (Sec. III.D) and the rate
   limit; the held command eta*_d = s (omega, v_x) (zero-order hold); the law's state advanced
   by d tau = s * control_dt; the divergence checks;
2. every physics step: :meth:`ClosedLoop.torque_step` on torque plants (the torque layer turns
   the held command and the measured eta into side torques; velocity plants take eta*_d at the
   tick; the friction estimate reads the gyro, the wheel speeds and those torques); every
   ``k_log`` steps a logged sample of every active robot (:meth:`ClosedLoop.record`); the plant
   steps and each robot's tau advances by s * dt. For one robot on MuJoCo with a built-in torque
   layer the tick's steps are one native call, the torque steps after the first inside MuJoCo's
   step (``ssmr_mj.plant.native``; the same bits).

Observers (:class:`LoopObserver`) see each tick's, physics step's and sample's data; studies,
benchmarks and the environment use them instead of subclassing the loop.

Under scaling the whole closed loop runs on the scaled time tau (d tau/dt = s): the reference
clock, the oscillator and the filter; so the path is kept and the reference is slowed down.

A diverging robot stops alone: a MuJoCo warning or a non-finite state (reported by the plant), a
law whose conditions fail, a friction estimate that is not finite, or an unstable state
(``DIVERGENCE``) stops that robot, keeps its samples up to then, and records its reason and step;
the others run on. On an unstable state the offending sample is logged before the robot stops.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from ssmr_mj.controllers._bind import bind_kernel
from ssmr_mj.controllers._jit import kernel
from ssmr_mj.controllers.laws import N_CMD, command_records
from ssmr_mj.controllers.references import RefArrays
from ssmr_mj.controllers.sides import count_saturated

from . import command
from .adapters import LoopViews
from .command import DIVERGENCE, CommandLimits, CommandState, shape_commands
from .limits import A_MAX_COL
from .runlog import BatchLog, SampleInputs, SampleLog, fill_sample


@dataclass
class LoopState:
    """Per-robot state of the loop between ticks (all arrays have the robot first).

    Attributes:
        active: (N,) robots still running.
        tau: (N,) scaled time [s] (reference clock).
        s: (N,) scaling factor of the held command [-].
        eta_d: (N, 2) held command (omega_d [rad/s], v_xd [m/s]), body frame, after scaling.
        cmd: (N, N_CMD) the law's last output (``controllers.laws.CMD`` columns), what the law
            writes (``KinematicLawBatch.compute``).
        cmd_rec: (N,) the same memory as records (``controllers.laws.CMD_DTYPE``: ``omega``,
            ``v_x``, ``z``, ... by name), what the loop's kernels read.
        cross: (N, 2) the law's coupling for the torque layer (held).
        raw_prev: (N, 2) the previous tick's unscaled command (rate limit).
        dtau_prev: (N,) d tau of the previous tick [s].
        has_prev: (N,) a previous tick exists (rate limit).
        rate_misses: (N,) ticks whose rate limit could not be met.
        sat_steps: (N,) saturated torque steps since the last sample.
        last_sample: (N,) the physics step of each robot's last sample (-1: none yet).
        steps: (N,) physics steps each robot completed.
        reason: one line per robot that stopped early, else None (set when it stops).
    """

    n: int
    active: np.ndarray = field(init=False)
    tau: np.ndarray = field(init=False)
    s: np.ndarray = field(init=False)
    eta_d: np.ndarray = field(init=False)
    cmd: np.ndarray = field(init=False)
    cmd_rec: np.ndarray = field(init=False)
    cross: np.ndarray = field(init=False)
    raw_prev: np.ndarray = field(init=False)
    dtau_prev: np.ndarray = field(init=False)
    has_prev: np.ndarray = field(init=False)
    rate_misses: np.ndarray = field(init=False)
    sat_steps: np.ndarray = field(init=False)
    last_sample: np.ndarray = field(init=False)
    steps: np.ndarray = field(init=False)
    reason: list[str | None] = field(init=False)

    def __post_init__(self) -> None:
        n = self.n
        self.active = np.ones(n, dtype=bool)
        self.tau = np.zeros(n)
        self.s = np.ones(n)
        self.eta_d = np.zeros((n, 2))
        self.cmd = np.full((n, N_CMD), np.nan)
        self.cmd_rec = command_records(self.cmd)  # one view for the run, not one per tick
        self.cross = np.zeros((n, 2))
        self.raw_prev = np.zeros((n, 2))
        self.dtau_prev = np.ones(n)
        self.has_prev = np.zeros(n, dtype=bool)
        self.rate_misses = np.zeros(n, dtype=np.int64)
        self.sat_steps = np.zeros(n, dtype=np.int64)
        self.last_sample = np.full(n, -1, dtype=np.int64)
        self.steps = np.zeros(n, dtype=np.int64)
        self.reason = [None] * n


class LoopObserver(Protocol):
    """What sees the loop's data without subclassing it: any object with some of these methods
    (each is optional; a missing one costs nothing), given to ``ClosedLoop(..., observers=)``.

    Each gets the loop itself; what it reads there is the loop's live arrays, valid during the
    call (copy what you keep): ``loop.state`` (``LoopState``: the held command ``eta_d``, the
    scaling ``s``, the law's output ``cmd`` and its records ``cmd_rec``, the clock ``tau``,
    ``active``), ``loop.ref`` (the reference of the tick), ``loop.side_torques``,
    ``loop.wheel_mu``, ``loop.p.plant`` (``q``, ``eta``, ``wheel_speed``), ``loop.log`` (the
    samples so far). An observer must not write them: the run's bits do not depend on its
    observers (tested).

    - ``on_reset(loop)``: after :meth:`ClosedLoop.reset` bound the arrays, before the first tick.
    - ``on_tick(loop, k)``: after the control tick at physics step k (t = k dt [s]): the held
      command and the law's output are the tick's; the robots stopped at it are inactive.
    - ``on_physics_step(loop, k)``: after the torque layer at step k, before the plant step
      (the side torques of that step); every step: keep it cheap.
    - ``on_sample(loop, k, which, row)``: after the logged sample at step k was written to row
      ``row`` of the robots in ``which`` (N,) bool.
    - ``on_end(loop)``: the run is over (``loop.done``; ``loop.state.steps``, ``reason``).
    """


def reason(code: int, q: np.ndarray, eta: np.ndarray, ref_q: np.ndarray, t: float) -> str:
    """The one line of a ``ssmr_mj.command`` stop code of a robot with pose q (3,) world,
    velocity eta (3,) body and reference pose ref_q (3,), at t [s]."""
    if code == command.UNSTABLE_NONFINITE:
        return f"non-finite state at t = {t:.3f} s: q = {q}, eta = {eta}"
    if code == command.UNSTABLE_SPEED:
        return f"unstable: body speed {eta[1:]} m/s beyond {DIVERGENCE['speed']} at t = {t:.3f} s"
    if code == command.UNSTABLE_OMEGA:
        lim = DIVERGENCE["omega"]
        return f"unstable: yaw rate {eta[0]:.1f} rad/s beyond {lim} at t = {t:.3f} s"
    err_pos = float(np.hypot(q[1] - ref_q[1], q[2] - ref_q[2]))
    return f"unstable: position error {err_pos:.1f} m at t = {t:.3f} s"


class ClosedLoop:
    """N robots' closed loop: reference -> kinematic law -> scaling -> torque layer -> plant.

    Args:
        parts: the batch's components (``ssmr_mj.batch.BatchParts``, built by ``build_batch``).
        log: the preallocated log to fill (``ssmr_mj.runlog.BatchLog``).
        observers: what sees the loop's data (:class:`LoopObserver`).
        native: step a tick's physics in one native call where the run allows it (one MuJoCo
            robot, a built-in torque layer, no ``on_physics_step`` observer, samples at tick
            starts: ``ssmr_mj.plant.native``); the same bits as step by step, which False forces.
    """

    def __init__(
        self,
        parts: Any,  # ssmr_mj.batch.BatchParts (same layer: not imported)
        log: BatchLog,
        observers: Sequence[LoopObserver] = (),
        native: bool = True,
    ) -> None:
        self.p = parts
        self.native = native  # a tick in one native call where it can be (see reset)
        self.log = log
        self.state: LoopState  # built by reset()
        self.observers = list(observers)
        self.k = 0  # the physics step of the next tick's start
        self.done = True  # until reset()
        self._clock = 0  # the step the scaled clock has reached
        self._progress: Callable[[float], None] | None = None
        self._on_tick: tuple[Callable[..., object], ...] = ()
        self._on_step: tuple[Callable[..., object], ...] = ()
        self._on_sample: tuple[Callable[..., object], ...] = ()
        self._on_end: tuple[Callable[..., object], ...] = ()
        self.dt = float(parts.dt)
        self.ctrl_dt = parts.k_ctrl * self.dt  # the tick's length in physics steps
        self._mu = np.zeros((parts.n, 4))
        self._status = np.zeros(parts.n, dtype=np.int32)
        self._code = np.zeros(parts.n, dtype=np.int64)
        self._dtau = np.zeros(parts.n)
        self._tau_side = np.zeros((parts.n, 2))
        self._sat = np.zeros(parts.n, dtype=bool)
        self._stopping = np.zeros(parts.n, dtype=bool)  # unstable at this tick: logged, stopped
        self._unstable: list[tuple[int, str]] = []  # those robots and their reasons
        self._moving = np.ones(parts.n, dtype=bool)  # active and not stopping: gets torques
        # a user's reference is first sampled at the first tick, after its reset
        user_ref = hasattr(parts.reference, "failures")
        self._ref = (
            RefArrays.empty(parts.n) if user_ref else parts.reference.sample(np.zeros(parts.n))
        )
        self._torque = parts.plant.input_kind == "torque"
        self._layer_step: Callable[[], None] | None = None
        self._drive: Callable[[], None] | None = None
        self._estimate_step: Callable[[], object] = _nothing
        self._count_saturated: Callable[[], object] = _nothing
        self._known_failed = 0
        self._n_active = 0  # the robots still running (reset)
        self._row = 0  # the next row of the running robots (they share their sample count)
        self._fill: Callable[..., object] = _nothing  # fill_sample, its records bound (reset)
        self._shape: Callable[..., object] = _nothing  # shape_commands, bound (_bind_shape)
        self._shaped_ref_q: np.ndarray | None = None  # the reference pose it was bound for
        self.views: LoopViews | None = None  # what a user's component reads (reset)
        # a reference or torque layer of the user's may stop robots (``failures``)
        self._ref_failures = hasattr(parts.reference, "failures")
        self._layer_failures = parts.layer is not None and hasattr(parts.layer, "failures")
        self._native: Any = None  # the plant's native tick (reset), or None: step by step

    # ------------------------------------------------------------------ lifecycle
    def reset(self) -> None:
        """Every robot to its scenario's initial state; the law and the torque layer restarted."""
        p = self.p
        p.plant.reset(p.q0, p.eta0)
        p.law.reset()
        self.state = st = LoopState(p.n)
        self._n_active = p.n  # st.active.sum(), kept by _stop (the only place that clears it)
        self._moving[:] = True
        self._stopping[:] = False
        self._unstable = []
        self._known_failed = 0
        self._row = 0
        self.k = 0
        self._clock = 0
        self.done = False
        p.friction.reset()
        self._attach()
        fr = p.friction
        inputs = SampleInputs(
            dt=self.dt, tau=st.tau, s=st.s, ref_q=self._ref.q, q=p.plant.q, eta_d=st.eta_d,
            cmd=st.cmd_rec, mu_now=self._mu, has_mu=p.terrain is not None, mu_hat=fr.mu_hat,
            mu_used=fr.mu_used, scaled=p.scaled, limits=p.limits, a_col=A_MAX_COL,
            torque_plant=self._torque, tau_side=self._tau_side, moving=self._moving,
            last_sample=st.last_sample, sat_steps=st.sat_steps, count=self.log.count,
        )  # fmt: skip
        # called as (which, row, k): which is st.active or self._stopping, (N,) bool
        self._fill = bind_kernel(
            fill_sample, inputs, SampleLog.of(self.log.signals), given=(st.active, self.k, self.k)
        )
        self._bind_shape(self._ref.q)
        if p.layer is not None:
            p.layer.reset()
            ws = p.plant.wheel_speed if p.layer.needs_wheel_speed else None
            # the torque layer's per-step call, its arrays bound once (updated in place)
            self._layer_step = p.layer.bind(
                p.plant.eta, ws, st.eta_d, st.cross, self.dt, self._moving, self._tau_side,
                self._sat,
            )  # fmt: skip
            self._drive = p.plant.bind_side_torques(self._tau_side, self._moving)
            est = p.friction.bind(p.plant, self._tau_side, self.dt, self._moving)
            self._estimate_step = est if est is not None else _nothing
            self._count_saturated = bind_kernel(count_saturated, st.sat_steps, self._sat)
        self._bind_observers()
        self._bind_native()

    def _bind_native(self) -> None:
        """A tick's physics steps in one native call (``ssmr_mj.plant.native``) where the run
        allows it: ``native``, a plant that offers it (one MuJoCo robot), a built-in torque
        layer (``kernel_call``), no observer's ``on_physics_step`` and samples at tick starts
        only. The same bits as step by step; the ticks it cannot take go step by step."""
        p, st = self.p, self.state
        self._native = None
        bind = getattr(p.plant, "bind_native", None)
        call = getattr(p.layer, "kernel_call", None)
        if not self.native or bind is None or call is None or self._on_step:
            return
        if self._layer_failures or p.k_log % p.k_ctrl != 0:
            return
        ws = p.plant.wheel_speed if p.layer.needs_wheel_speed else None
        fn, args = call(
            p.plant.eta, ws, st.eta_d, st.cross, self.dt, self._moving, self._tau_side, self._sat
        )
        self._native = bind(fn, args, self._moving, st.sat_steps, p.friction.measurement())

    def _bind_shape(self, ref_q: np.ndarray) -> None:
        """Bind ``ssmr_mj.command.shape_commands`` to this run's arrays (its records, the law's
        output, the plant's state), called with the reference pose ref_q (N, 3) of the type of
        the one given here."""
        p, st = self.p, self.state
        lim = CommandLimits(
            scaled=p.scaled, limits=p.limits, rated=p.rated, rates=p.rates,
            follows=p.friction.follows, ctrl_dt=self.ctrl_dt, control_dt=p.control_dt,
        )  # fmt: skip
        out = CommandState(
            s=st.s, eta_d=st.eta_d, cross=st.cross, raw_prev=st.raw_prev, dtau_prev=st.dtau_prev,
            has_prev=st.has_prev, misses=st.rate_misses, dtau=self._dtau, code=self._code,
        )  # fmt: skip
        args = (lim, out, st.cmd_rec, self._status, st.active, p.plant.q, p.plant.eta)
        self._shape = bind_kernel(shape_commands, *args, given=(ref_q,))
        self._shaped_ref_q = ref_q

    def add_observer(self, observer: LoopObserver) -> None:
        """Add an observer (:class:`LoopObserver`); it takes effect at the next :meth:`reset`."""
        self.observers.append(observer)

    def _bind_observers(self) -> None:
        """The observers' hooks, by place (a hook an observer lacks costs nothing), and their
        ``on_reset``."""

        def hooks(name: str) -> tuple[Callable[..., object], ...]:
            return tuple(getattr(o, name) for o in self.observers if hasattr(o, name))

        self._on_tick = hooks("on_tick")
        self._on_step = hooks("on_physics_step")
        self._on_sample = hooks("on_sample")
        self._on_end = hooks("on_end")
        for on_reset in hooks("on_reset"):
            on_reset(self)

    def _attach(self) -> None:
        """Give the loop's arrays (``ssmr_mj.adapters.LoopViews``) to the components that read
        them (a user's, through ``attach``), and reset a user's reference."""
        p, st = self.p, self.state
        plant = p.plant
        gyro = None
        if self._torque and p.gyro_adr >= 0:
            gyro = plant.batch.bind("sensordata")[:, p.gyro_adr : p.gyro_adr + 3]
        self.views = LoopViews(
            st.tau, plant.q, plant.eta, self._ref, getattr(plant, "wheel_speed", None), gyro
        )
        for part in (p.law, p.layer, p.reference):
            attach = getattr(part, "attach", None)
            if attach is not None:
                attach(self.views)
        if self._ref_failures:
            p.reference.reset(p.geometry)

    def _drain(self, part: Any, k: int | None) -> None:
        """Stop the robots a user's component failed (``part.failures``): at step k, or at their
        last good step when k is None (a physics step's)."""
        st = self.state
        for i, why in part.failures:
            if st.active[i]:
                steps = k if k is not None else round(float(self.p.plant.t[i]) / self.dt)
                t = steps * self.dt
                self._stop(i, steps, f"stopped at t = {t:.3f} s: {why}")
        part.failures.clear()
        self._moving &= st.active

    def _stop(self, i: int, k: int, reason: str) -> None:
        st = self.state
        if st.active[i]:
            self._n_active -= 1
        st.active[i] = False
        st.reason[i] = reason
        st.steps[i] = k

    def _collect_plant_failures(self) -> None:
        """Robots the plant stopped in a step: stop them with its reason, at their last good
        step (``plant.t``)."""
        p, st = self.p, self.state
        self._known_failed = p.plant.n_failed
        for i in np.flatnonzero(p.plant.failed & st.active):
            steps = round(float(p.plant.t[i]) / self.dt)
            self._stop(int(i), steps, p.plant.reasons[i] or "the plant failed")
        self._moving &= st.active

    # ------------------------------------------------------------------ the three places
    def control_tick(self, k: int) -> None:
        """Before the physics: friction, reference, law, scaling, held command, checks."""
        p, st = self.p, self.state
        t = k * self.dt
        act = st.active
        if p.terrain is not None:
            p.terrain.mu(t, p.plant.wheel_contact_xy(), self._mu)
            p.plant.set_friction(self._mu)
        mu_true = self._mu if p.terrain is not None else None
        for i in p.friction.tick(mu_true, act, p.limits, p.rates, self.ctrl_dt):
            why = "the friction estimate mu_hat is not finite (a gyro, wheel speed or torque was)"
            self._stop(int(i), k, f"stopped at t = {t:.3f} s: {why}")
        act = st.active
        ref = p.reference.sample(st.tau, self._ref)
        self._ref = ref
        if self._ref_failures and p.reference.failures:
            self._drain(p.reference, k)
        q, eta = p.plant.q, p.plant.eta
        status = self._status
        status.fill(0)
        p.law.compute(q, ref, act, st.cmd, status)
        code = self._code
        if ref.q is not self._shaped_ref_q:  # a reference that gave new arrays: bind those
            self._bind_shape(ref.q)
        stopping = self._stopping
        if self._unstable:  # the last tick's unstable robots (stopped since)
            stopping.fill(False)
            self._unstable = []
        if self._shape(ref.q):  # rare: an active robot's code is not 0; name each one's reason
            for i in np.flatnonzero(act & (code != 0)).tolist():
                c = int(code[i])
                if c == command.LAW:
                    why = p.law.describe(int(status[i]), i)
                    self._stop(i, k, f"stopped at t = {t:.3f} s: {why}")
                elif c == command.NONFINITE:
                    raw = st.cmd[i, :2]
                    self._stop(i, k, f"the kinematic law gave {raw} at t = {t:.3f} s")
                else:  # unstable: log this last sample, then stop the robot (run)
                    stopping[i] = True
                    self._unstable.append((i, reason(c, q[i], eta[i], ref.q[i], t)))
            act = st.active
        p.law.advance(self._dtau, act)
        if self._unstable:
            np.logical_and(act, ~stopping, out=self._moving)
        else:
            np.copyto(self._moving, act)
        if not self._torque:
            p.plant.set_velocity(st.eta_d, self._moving)

    def torque_step(self) -> None:
        """The torque layer, every physics step of a torque plant: held command -> side torques
        of the moving robots, given to the plant, read by the friction estimate and counted when
        saturated (four calls bound once in :meth:`reset`, one kernel each)."""
        self._layer_step()  # type: ignore[misc]
        if self._layer_failures and self.p.layer.failures:
            self._drain(self.p.layer, None)
        self._drive()  # type: ignore[misc]
        self._estimate_step()
        self._count_saturated()

    def measure(self, which: np.ndarray) -> None:
        """Before the tick: the plant's state at t_k (pose, velocity, wheels, loads) of the running
        robots in ``which`` (N,) bool into their next row (counted by :meth:`record`)."""
        if self._any(which):
            self.p.plant.measure(self.log.signals, self._row, which)

    def _any(self, which: np.ndarray) -> bool:
        """``which.any()``; for the live mask ``state.active`` the running count (kept by
        :meth:`_stop`), without a reduction."""
        return self._n_active > 0 if which is self.state.active else bool(which.any())

    def record(self, k: int, which: np.ndarray, measured: bool) -> None:
        """After the torque layer: one sample of the running robots in ``which`` (N,) bool, at
        their next row: the tick's command and law outputs, the torques and the friction in force
        from t_k on (``ssmr_mj.runlog.fill_sample``, arguments bound in :meth:`reset`), and
        (unless ``measured`` before the tick) the plant's state.

        The running robots share their row (every one is sampled at every logged step; a robot
        that stops stops counting): :meth:`run` moves it on after each logged sample."""
        if not self._any(which):
            return
        if not measured:
            self.p.plant.measure(self.log.signals, self._row, which)
        self._fill(which, self._row, k)

    # ------------------------------------------------------------------ one control tick
    def step(self) -> bool:
        """One control period of every robot, top to bottom (dm_control's ``Environment.step``).

        Before the physics, at step k0 (t_k0 = k0 dt): the scaled clock to t_k0 and the plant's
        failures collected; the state measured if k0 is logged; :meth:`control_tick`; a robot
        found unstable logged once more and stopped; the observers' ``on_tick``. The physics: the
        tick's ``k_ctrl`` steps k0 .. k0 + k_ctrl - 1, each the torque layer
        (:meth:`torque_step`, torque plants), the observers' ``on_physics_step``, the sample if
        the step is logged (measured before the torque layer, written after it:
        :meth:`record`, then the observers' ``on_sample``) and the plant step. After them: the
        clock to t_k0+k_ctrl and the plant's failures collected, so that :attr:`state` and the
        plant are those of the next tick's start.

        The run's last tick, at k = ``n_steps``, has no plant step (it logs the final sample).

        Returns:
            whether another tick follows (False: every robot stopped or the run is over).
        """
        if self.done:
            return False
        p, st = self.p, self.state
        k0, k_log, n_steps = self.k, p.k_log, p.n_steps
        # before the physics: the control tick
        if not self._sync(k0):
            return self._finish(k0)
        logged = k0 % k_log == 0
        if logged:
            self.measure(st.active)
        self.control_tick(k0)
        if self._unstable:  # log the offending sample, then stop
            self.record(k0, self._stopping, measured=logged)
            for on_sample in self._on_sample:
                on_sample(self, k0, self._stopping, self._row)
            for i, why in self._unstable:
                self._stop(i, k0, why)
        if self._n_active == 0:
            return self._finish(k0)
        for on_tick in self._on_tick:
            on_tick(self, k0)
        # the physics steps of the tick
        torque, plant, on_step = self._torque, p.plant, self._on_step
        k_end = min(k0 + p.k_ctrl, n_steps + 1)
        # the tick in one native call: a whole tick that ends before the run's last step
        native = self._native is not None and k_end - k0 == p.k_ctrl and k_end <= n_steps
        for k in range(k0, k_end):
            logged = k % k_log == 0
            if logged and k != k0:
                if not self._sync(k):
                    return self._finish(k)
                self.measure(st.active)
            if torque:
                self.torque_step()
            for hook in on_step:
                hook(self, k)
            if logged:
                self._sample(k)
            if k == n_steps:
                return self._finish(k)
            if native:  # steps k0 .. k_end - 1, the torque layers of k0 + 1 .. in the callback
                left = plant.step_native(self._native, k_end - k0, self._moving)
                if left is not None:
                    for _ in range(left):  # MuJoCo stopped the robot: the rest step by step
                        self.torque_step()
                    break
                native = False  # not taken: this tick step by step
            plant.step(self._moving)
        # after the physics: the clock and the failures at the next tick's start
        self.k = k_end
        if not self._sync(k_end):
            return self._finish(k_end)
        return True

    def run(self, progress: Callable[[float], None] | None = None) -> None:
        """Step every robot from its initial state (:meth:`reset` first) to the end of the run
        or until every robot stopped: :meth:`step` until it returns False.

        Args:
            progress: called with the simulated time [s] after each logged sample.
        """
        self._progress = progress
        try:
            while self.step():
                pass
        finally:
            self._progress = None

    @property
    def t(self) -> float:
        """The simulated time [s] of the next tick's start (``k`` dt)."""
        return self.k * self.dt

    @property
    def ref(self) -> RefArrays:
        """The reference sampled at the last control tick (each robot's tau; world frame)."""
        return self._ref

    @property
    def side_torques(self) -> np.ndarray:
        """(N, 2) the side torques (tau_L, tau_R) [N m] of the last physics step (torque plants)."""
        return self._tau_side

    @property
    def wheel_mu(self) -> np.ndarray:
        """(N, 4) each wheel's friction coefficient [-] set at the last tick (terrain only)."""
        return self._mu

    def _sync(self, k: int) -> bool:
        """The scaled clock and the plant's failures up to step k; whether any robot runs."""
        st = self.state
        # tau advances by s * dt each step (in a kernel: the same sum, once per tick or sample)
        if k != self._clock:  # (the tick's start is the last tick's end: already there)
            advance_clock(st.tau, st.s, self.dt, k - self._clock, st.active)
            self._clock = k
        if self.p.plant.n_failed != self._known_failed:
            self._collect_plant_failures()
        return self._n_active > 0

    def _sample(self, k: int) -> None:
        """The logged sample at step k of the running robots, then the observers'."""
        st = self.state
        which = st.active
        row = self._row
        self.record(k, which, measured=True)
        self._row += 1
        for on_sample in self._on_sample:
            on_sample(self, k, which, row)
        if self._progress is not None:
            self._progress(k * self.dt)

    def _finish(self, k: int) -> bool:
        """The run is over at step k: the last failures collected, each robot's step count."""
        if self.p.plant.n_failed != self._known_failed:
            self._collect_plant_failures()
        st = self.state
        st.steps[st.active] = k
        self.k = k
        self.done = True
        for on_end in self._on_end:
            on_end(self)
        return False


def _nothing() -> None:
    """The per-step call of a part that is not there (no friction estimate)."""


@kernel
def advance_clock(tau: np.ndarray, s: np.ndarray, dt: float, m: int, active: np.ndarray) -> None:
    """tau_i += s_i dt, m times, for the active robots: the scaled clock over m physics steps.

    The same m additions as one per step (so the same bits), done once per tick or sample.
    """
    for i in range(tau.shape[0]):
        if active[i]:
            h = s[i] * dt
            x = tau[i]
            for _ in range(m):
                x += h
            tau[i] = x
