"""Cost of the closed loop against its physics, for one robot and for batches (issue 8 targets).

Run: ``python benchmarks/bench_closed_loop.py [--quick] [--scenario NAME] [--duration S]
[--batch-duration S] [--sizes 64 256] [--seeds 64] [--seeds-duration S] [--profile] [--ticks]``.

``--quick`` (what ``ssmr-mj bench`` runs by default) measures the same three ratios in seconds
instead of minutes: part 1 over 20 s of the scenario, best of 2 rounds; part 2 at N = 64 only
over 2 s, one round, against the exact replay only; part 3 with 16 seeds of 3 s. Quick figures
are noisier than the full run's (fewer rounds, shorter runs on a shared machine), and short runs
weigh fixed costs more: parts 1 and 2 print the closed loop's fixed cost (building the plant, the
metrics: a run of two ticks) beside their ratios, which it inflates by that share (judged as
measured, never corrected: the replays' times are of their stepping alone); a short sequential
run of part 3 pays its build more often, which favours the batch. The README's table is from the
full run. Every target is marked ok or MISSED.

All figures are measured in this one process, the ratios from runs made back to back; the
scenario is the paper's (``figure-eight``, 60 s) with recording off. Two replays stand for "its
physics":

- *sampled*: the run's logged side torques (one per 10 ms sample), each held for its log period,
  through ``mujoco.mj_step`` (N = 1) or a raw ``mujoco.batch.Batch.step`` (N robots): the issue's
  definition. The held torques drive a different, smoother motion, whose contact solves are
  cheaper than the closed loop's;
- *exact*: the torques the torque layer applied at every physics step, recorded from the run
  itself: the replay is the run's own trajectory bit for bit (checked), so the ratio is the
  loop's cost beyond exactly its physics.

1. N = 1: ``ssmr_mj.runner.run`` (reference, law, scaling, friction, torque layer, friction
   estimate, logging, metrics, building the plant) over each replay. Target <= 3.0, goal <= 2.0.
   The run steps each tick in one native call (``ssmr_mj.plant.native``); beside it, the loop
   alone step by step over the loop alone with native ticks, the gain of that call.
2. N = 64 and 256 on all cores: ``run_batch`` of N seeds per robot-step over each replay of the
   same N robots, per robot-step (``--batch-duration``, default 20 s: the ratio does not depend on
   it, and 256 robots x 60 s take minutes a run). Target <= 1.5, goal <= 1.2.
3. 64 seeds of the paper scenario: 64 sequential single runs against one batch of 64, wall time.
   Target >= 4, goal >= 6.

Each wall time is the best of ``--repeat`` rounds (default 2), the closed loop and its replays
alternating within a round. With ``--ticks`` part 1 also times every control tick of the loop
(``ClosedLoop.step``) and the exact replay's ``k_ctrl`` steps of each tick and prints their
10th percentiles and medians and the ratios of those: on a shared machine a burst of another
process's load stretches some ticks of one run but hardly moves the lower quantiles, which
separate two versions of the loop where the best whole-run wall times do not (the loop's ticks
are timed natively and step by step, ``native=False``, both against the replay). With
``--profile`` the N = 1 run is profiled and its time grouped by layer (plant, torque layer,
kinematic law, friction, loop, log): where the remaining time goes.
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import pstats
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from mujoco.batch import Batch

# a benchmark measures the checkout it is in, even where another ssmr-mj is installed
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from ssmr_mj.batch import build_batch
from ssmr_mj.errors import SimulationError, SsmrError
from ssmr_mj.loop import ClosedLoop
from ssmr_mj.model import RobotIds, load_model
from ssmr_mj.plant import MujocoBatchPlant
from ssmr_mj.plant.layout import raw_batch_step
from ssmr_mj.runlog import BatchLog
from ssmr_mj.runner import RunResult, run, run_batch
from ssmr_mj.scenario import Scenario, load_scenario, resolve_scene, with_overrides

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _targets import target


class _PlantInputs:
    """A loop observer (``ssmr_mj.loop.LoopObserver``) recording the plant's inputs: the side
    torques of every physics step and the wheel friction set at every control tick."""

    def __init__(self, parts, steps: int) -> None:  # type: ignore[no-untyped-def]
        self.applied = np.zeros((steps + 1, parts.n, 2))
        self.friction = np.zeros((steps // parts.k_ctrl + 1, parts.n, 4))

    def on_physics_step(self, loop: ClosedLoop, k: int) -> None:
        self.applied[k] = loop.side_torques

    def on_tick(self, loop: ClosedLoop, k: int) -> None:
        self.friction[k // loop.p.k_ctrl] = loop.p.plant.friction()


@dataclass
class Inputs:
    """What the plant was given in a run, and where it ended (to check a replay is exact)."""

    torques: np.ndarray  # (steps + 1, N, 2) side torques [N m] of every physics step
    friction: np.ndarray  # (ticks, N, 4) wheel friction [-] from each control tick on
    k_ctrl: int
    final: np.ndarray  # (N, nq + nv) MuJoCo qpos, qvel at the end


def plant_inputs(scenarios: list[Scenario]) -> Inputs:
    """One run of the scenarios as a batch, recording the plant's inputs."""
    bp = build_batch(scenarios)
    seen = _PlantInputs(bp, bp.n_steps)
    loop = ClosedLoop(bp, BatchLog(bp.n, bp.n_samples, len(bp.bodies)), observers=[seen])
    loop.reset()
    loop.run()
    if not loop.state.active.all():
        raise SimulationError("bench: a run diverged")
    b = bp.plant.batch
    final = np.concatenate([b.bind("qpos"), b.bind("qvel")], axis=1).copy()
    return Inputs(seen.applied, seen.friction, bp.k_ctrl, final)


def exact_replay(sc: Scenario, inp: Inputs) -> float:
    """Wall time [s] of replaying a run's plant inputs through mj_step (N = 1) or a raw
    Batch.step (N > 1) from the robots' initial states; the run's final state must come out
    bit for bit (else the replay is not the run's physics and this raises)."""
    m = load_model(resolve_scene(sc))
    ids = RobotIds.resolve(m)
    n = inp.torques.shape[1]
    plant = MujocoBatchPlant(m, n=n)  # to place the robots as the run did
    plant.reset(np.tile(np.asarray(sc.initial.q, float), (n, 1)))
    tau = np.repeat(0.5 * inp.torques, 2, axis=2)  # (steps + 1, n, 4): each side split in two
    steps, kc, geoms = inp.torques.shape[0] - 1, inp.k_ctrl, ids.wheel_geoms
    if n == 1:
        d = plant.batch.get_data(0)
        m = plant.batch.get_model(0)
        ctrl, adr, fr, step = d.ctrl, ids.ctrl, m.geom_friction, mujoco.mj_step
        t0 = time.perf_counter()
        for k in range(steps):
            if k % kc == 0:
                fr[geoms, 0] = inp.friction[k // kc, 0]
            ctrl[adr] = tau[k, 0]
            step(m, d)
        wall = time.perf_counter() - t0
        final = np.concatenate([d.qpos, d.qvel])[None]
    else:
        b = plant.batch
        ctrl, fr, raw = b.bind("ctrl"), b.expand("geom_friction"), raw_batch_step(b)
        t0 = time.perf_counter()
        for k in range(steps):
            if k % kc == 0:
                fr[:, geoms, 0] = inp.friction[k // kc]
            ctrl[:, ids.ctrl] = tau[k]
            raw(None, 1, 0)
        wall = time.perf_counter() - t0
        final = np.concatenate([b.bind("qpos"), b.bind("qvel")], axis=1)
    if final.tobytes() != inp.final.tobytes():
        raise SimulationError("bench: the exact replay did not reproduce the run")
    return wall


def tick_walls(sc: Scenario, inp: Inputs, rounds: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Wall times [s] of every control tick, N = 1: ``ClosedLoop.step`` of the run (its reset
    and build excluded), the same step by step (``native=False``) and the exact replay's
    ``k_ctrl`` mj_steps of each tick, ``rounds`` runs of each, alternating. Their quantiles judge
    the loop on a shared machine, where a burst of another process's load stretches a few ticks,
    not the lower quantiles."""
    loop_walls, replay_walls, step_walls = [], [], []
    m = load_model(resolve_scene(sc))
    ids = RobotIds.resolve(m)
    tau = np.repeat(0.5 * inp.torques, 2, axis=2)
    steps, kc, geoms = inp.torques.shape[0] - 1, inp.k_ctrl, ids.wheel_geoms
    clock = time.perf_counter
    for _ in range(rounds):
        for native, walls in ((True, loop_walls), (False, step_walls)):
            bp = build_batch([sc])
            loop = ClosedLoop(bp, BatchLog(bp.n, bp.n_samples, len(bp.bodies)), native=native)
            loop.reset()
            more = True
            while more:
                t0 = clock()
                more = loop.step()
                walls.append(clock() - t0)
            walls.pop()  # the last tick logs the final sample only
        plant = MujocoBatchPlant(m, n=1)
        plant.reset(np.asarray(sc.initial.q, float)[None])
        d, mm = plant.batch.get_data(0), plant.batch.get_model(0)
        ctrl, adr, fr, step = d.ctrl, ids.ctrl, mm.geom_friction, mujoco.mj_step
        for k0 in range(0, steps, kc):
            t0 = clock()
            fr[geoms, 0] = inp.friction[k0 // kc, 0]
            for k in range(k0, min(k0 + kc, steps)):
                ctrl[adr] = tau[k, 0]
                step(mm, d)
            replay_walls.append(clock() - t0)
        if np.concatenate([d.qpos, d.qvel]).tobytes() != inp.final.tobytes():
            raise SimulationError("bench: the per-tick replay did not reproduce the run")
    return np.array(loop_walls), np.array(replay_walls), np.array(step_walls)


def _wheel_torques(result: RunResult) -> np.ndarray:
    """(n_samples, 4) per-wheel torques [N m] of a run's log: each side's torque split in two."""
    tau = result.log["torque"]
    return 0.5 * np.column_stack((tau[:, 0], tau[:, 0], tau[:, 1], tau[:, 1]))


def replay(sc: Scenario, result: RunResult) -> float:
    """Wall time [s] of a Python mj_step loop over the run's steps under its logged torques."""
    m = load_model(resolve_scene(sc))
    ids = RobotIds.resolve(m)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, ids.home_key)
    mujoco.mj_forward(m, d)
    tau = _wheel_torques(result)
    k_log = round(sc.rates.log_dt / m.opt.timestep)
    steps = int(result.metrics["steps"])
    ctrl, adr, step = d.ctrl, ids.ctrl, mujoco.mj_step
    t0 = time.perf_counter()
    for k in range(steps):
        if k % k_log == 0:
            ctrl[adr] = tau[k // k_log]
        step(m, d)
    return time.perf_counter() - t0


def raw_batch(sc: Scenario, result: RunResult, n: int) -> float:
    """Wall time [s] of raw Batch.step for n robots over the run's steps under its torques."""
    m = load_model(resolve_scene(sc))
    ids = RobotIds.resolve(m)
    b = Batch(m, n, nthread=0, persistent=True)
    b.reset(keyframe=ids.home_key)
    ctrl = b.bind("ctrl")
    tau = _wheel_torques(result)
    k_log = round(sc.rates.log_dt / m.opt.timestep)
    steps = int(result.metrics["steps"])
    t0 = time.perf_counter()
    for k in range(steps):
        if k % k_log == 0:
            ctrl[:, ids.ctrl] = tau[k // k_log]
        b.step()
    return time.perf_counter() - t0


def seeds(sc: Scenario, n: int) -> list[Scenario]:
    """n copies of the scenario with seeds 0 .. n-1 (each draws its own mu_i(t))."""
    return [dataclasses.replace(sc, seed=i) for i in range(n)]


def timed(fn, *args):
    t0 = time.perf_counter()
    out = fn(*args)
    return time.perf_counter() - t0, out


def _check(results: list[RunResult]) -> None:
    bad = [r for r in results if r.diverged]
    if bad:
        raise SimulationError(f"bench: a run diverged: {bad[0].reason}")


REPEAT = 2  # each wall time is the best of this many, the closed loop and its replays alternating


def best(repeat: int, *fns):  # type: ignore[no-untyped-def]
    """The smallest wall time of each of fns over ``repeat`` rounds, called in turn in every
    round (so a burst of load on this shared machine hits all of them alike)."""
    walls = [float("inf")] * len(fns)
    for _ in range(repeat):
        for j, fn in enumerate(fns):
            walls[j] = min(walls[j], fn())
    return walls


def loop_wall(sc: Scenario, native: bool) -> float:
    """Wall time [s] of the closed loop alone (``ClosedLoop.run``, no build, no metrics), its
    ticks in one native call each (``native``, ``ssmr_mj.plant.native``) or step by step."""
    bp = build_batch([sc])
    loop = ClosedLoop(bp, BatchLog(bp.n, bp.n_samples, len(bp.bodies)), native=native)
    loop.reset()
    if native and loop._native is None:
        raise SimulationError("bench: the run cannot take native ticks")
    t0 = time.perf_counter()
    loop.run()
    return time.perf_counter() - t0


def single(sc: Scenario, repeat: int = REPEAT, ticks: bool = False) -> None:
    result = run(sc)
    _check([result])
    steps = int(result.metrics["steps"])
    inputs = plant_inputs([sc])
    tiny = with_overrides(sc, duration=2 * sc.rates.control_dt)  # the run's fixed cost
    wall, rep, exact, fixed = best(
        repeat,
        lambda: timed(run, sc)[0],
        lambda: replay(sc, result),
        lambda: exact_replay(sc, inputs),
        lambda: timed(run, tiny)[0],
    )
    print(
        f"1. one robot, {sc.name}, {steps} physics steps ({result.metrics['duration_s']:g} s, "
        f"best of {repeat})"
    )
    print(f"   closed loop (runner.run)        {wall:7.2f} s  {wall / steps * 1e6:6.1f} us/step")
    print(f"   of which fixed (a 2-tick run)   {fixed:7.2f} s  ({100 * fixed / wall:.1f} % of it)")
    print(f"   sampled replay, mj_step         {rep:7.2f} s  {rep / steps * 1e6:6.1f} us/step")
    print(f"   exact replay, mj_step           {exact:7.2f} s  {exact / steps * 1e6:6.1f} us/step")
    verdict = target("closed loop / replay, N = 1 (exact)", wall / exact, "<=", 3.0)
    goal = "met" if wall / exact <= 2.0 else "not met"
    print(
        f"   ratio closed loop / replay: {wall / rep:.2f} sampled, {wall / exact:.2f} exact  "
        f"{verdict}, goal <= 2.0 ({goal})"
    )
    stepwise, native = best(repeat, lambda: loop_wall(sc, False), lambda: loop_wall(sc, True))
    print(
        f"   the loop alone, step by step / a tick in one native call: {stepwise:.2f} s / "
        f"{native:.2f} s = {stepwise / native:.2f} (the same bits; docs/plants.md)"
    )
    if ticks:
        lw, rw, sw = tick_walls(sc, inputs, repeat)
        q = {
            p: (np.percentile(lw, p), np.percentile(rw, p), np.percentile(sw, p)) for p in (10, 50)
        }
        print(
            f"   per tick ({lw.size} ticks): closed loop {q[10][0] * 1e6:.0f} us (10th "
            f"percentile), {q[50][0] * 1e6:.0f} us (median); exact replay {q[10][1] * 1e6:.0f}, "
            f"{q[50][1] * 1e6:.0f} us; ratio {q[10][0] / q[10][1]:.2f} (10th percentile), "
            f"{q[50][0] / q[50][1]:.2f} (median): less sensitive to another process's load"
        )
        print(
            f"   per tick, step by step: {q[10][2] * 1e6:.0f} us (10th percentile), "
            f"{q[50][2] * 1e6:.0f} us (median); over the exact replay {q[10][2] / q[10][1]:.2f}, "
            f"{q[50][2] / q[50][1]:.2f}; over the native ticks {q[10][2] / q[10][0]:.2f}, "
            f"{q[50][2] / q[50][0]:.2f}"
        )


def batches(sc: Scenario, sizes: list[int], repeat: int = REPEAT, sampled: bool = True) -> None:
    """Part 2; without ``sampled`` only the exact replay (the judged ratio), one run fewer."""
    print(f"2. batches of {sc.name} seeds, {sc.duration:g} s each, all cores (best of {repeat})")
    for n in sizes:
        scs = seeds(sc, n)
        inputs = plant_inputs(scs)
        steps = inputs.torques.shape[0] - 1
        results = run_batch(scs) if sampled else []
        _check(results)
        tiny = seeds(with_overrides(sc, duration=2 * sc.rates.control_dt), n)
        wall, raw, exact, fixed = best(
            repeat,
            lambda scs=scs: timed(run_batch, scs)[0],
            (lambda n=n, r=results[0]: raw_batch(sc, r, n)) if sampled else (lambda: float("nan")),
            lambda inputs=inputs: exact_replay(sc, inputs),
            lambda tiny=tiny: timed(run_batch, tiny)[0],
        )
        per = wall / (n * steps) * 1e6
        per_raw, per_exact = raw / (n * steps) * 1e6, exact / (n * steps) * 1e6
        verdict = target(f"run_batch / raw Batch.step, N = {n} (exact)", per / per_exact, "<=", 1.5)
        held = (
            f"raw Batch.step {per_raw:5.2f} sampled, {per_exact:5.2f} exact; ratio "
            f"{per / per_raw:.2f} sampled, {per / per_exact:.2f} exact"
            if sampled
            else f"raw Batch.step {per_exact:5.2f} exact; ratio {per / per_exact:.2f} exact"
        )
        print(f"   N = {n:4d}: run_batch {per:5.2f} us/robot-step; {held}  {verdict}, goal <= 1.2")
        print(
            f"            of run_batch's {wall:.2f} s, {fixed:.2f} s are fixed (a 2-tick batch: "
            f"{100 * fixed / wall:.1f} %)"
        )


def sequential_vs_batch(sc: Scenario, n: int) -> None:
    scs = seeds(sc, n)
    t_seq, singles = timed(lambda: [run(s) for s in scs])
    _check(singles)
    t_batch, together = timed(run_batch, scs)
    _check(together)
    per_seq = t_seq / n / int(singles[0].metrics["steps"]) * 1e6
    print(f"3. {n} seeds of {sc.name} ({sc.duration:g} s each)")
    print(f"   {n} sequential single runs {t_seq:7.1f} s, one batch {t_batch:7.1f} s")
    verdict = target(f"{n} sequential runs / one batch ({sc.duration:g} s)", t_seq / t_batch,
                     ">=", 4.0)  # fmt: skip
    print(f"   ratio sequential / batch: {t_seq / t_batch:.2f}  {verdict}, goal >= 6")
    print(
        f"   (a single run costs {per_seq:.1f} us/step; on these 2 cores a raw Batch.step of many "
        "robots is about 1.5-1.8x faster per robot than one mj_step, which bounds this ratio "
        "near that times the single run's own overhead ratio)"
    )


_LAYERS = (
    ("plant (mujoco.batch step, state read-out)", ("ssmr_mj/plant/", "ssmr_mj/plant_base.py",
                                                   "mujoco")),
    # the torque layer's kernel runs inside the loop's bound per-step call (``torque_step``)
    ("torque layer (bound kernel call)", ("loop.py:torque_step", "controllers/backstepping/",
                                          "controllers/wheel_pi.py", "controllers/velocity_pi.py",
                                          "controllers/laws.py", "controllers/_bind.py")),
    ("kinematic law, reference, scaling, limits", (
        "controllers/transverse/", "controllers/kanayama.py", "controllers/references.py",
        "controllers/scaling.py", "controllers/friction_estimate.py", "ssmr_mj/limits.py",
        "ssmr_mj/command.py")),
    ("input checks (controllers/_checks.py, numpy any/all)", (
        "controllers/_checks.py", "method 'reduce'", "method 'any'", "_wrapreduction",
        "_methods.py")),
    ("friction", ("ssmr_mj/friction/",)),
    ("log and metrics", ("ssmr_mj/runlog.py", "ssmr_mj/metrics.py")),
    ("loop", ("ssmr_mj/loop.py", "ssmr_mj/runner.py")),
)  # fmt: skip


def profile(sc: Scenario) -> None:
    prof = cProfile.Profile()
    prof.enable()
    run(sc)
    prof.disable()
    stats = pstats.Stats(prof)
    total = 0.0
    by_layer = dict.fromkeys([name for name, _ in _LAYERS] + ["other"], 0.0)
    others: list[tuple[float, str]] = []
    for (file, _, func), (_, _, tottime, _, _) in stats.stats.items():  # type: ignore[attr-defined]
        total += tottime
        where = f"{file}:{func}"
        for name, keys in _LAYERS:
            if any(key in where for key in keys):
                by_layer[name] += tottime
                break
        else:
            by_layer["other"] += tottime
            others.append((tottime, f"{Path(file).name}:{func}"))
    print(f"profile of one run of {sc.name} ({total:.2f} s of own time under cProfile):")
    for name, t in sorted(by_layer.items(), key=lambda kv: -kv[1]):
        print(f"   {name:<52} {t:6.2f} s  {100 * t / total:5.1f} %")
    top = ", ".join(f"{where} {t:.2f} s" for t, where in sorted(others, reverse=True)[:4])
    print(f"   other, largest: {top}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="figure-eight", help="built-in name or file")
    ap.add_argument("--duration", type=float, help="simulated time [s] (default: the scenario's)")
    ap.add_argument("--batch-duration", type=float, default=20.0,
                    help="simulated time [s] of part 2 (default 20)")  # fmt: skip
    ap.add_argument("--sizes", type=int, nargs="+", default=[64, 256], help="part 2 batch sizes")
    ap.add_argument("--seeds", type=int, default=64, help="part 3 runs")
    ap.add_argument("--seeds-duration", type=float,
                    help="simulated time [s] of part 3 (default: --duration)")  # fmt: skip
    ap.add_argument(
        "--quick",
        action="store_true",
        help="the ratios in seconds, noisier: 20 s (best of 2), N = 64 over 2 s, 16 x 3 s",
    )
    ap.add_argument("--repeat", type=int, default=REPEAT, help="rounds; the best is kept (2)")
    ap.add_argument("--profile", action="store_true", help="profile part 1 by layer")
    ap.add_argument(
        "--ticks",
        action="store_true",
        help="part 1 also per control tick: quantiles of the loop's and the exact replay's ticks",
    )
    args = ap.parse_args(argv)
    if args.quick:
        args.duration = args.duration or 20.0
        args.batch_duration, args.sizes, args.seeds = 2.0, [64], 16
        args.seeds_duration = args.seeds_duration or 3.0
        print(
            "quick: shorter runs and fewer rounds than the full run (--full of ssmr-mj bench), so "
            "these figures are noisier; the README's table is from the full run"
        )
    try:
        base = with_overrides(load_scenario(args.scenario), record=False, duration=args.duration)
        single(base, 2 if args.quick else args.repeat, ticks=args.ticks)
        batches(with_overrides(base, duration=args.batch_duration), args.sizes,
                1 if args.quick else args.repeat, sampled=not args.quick)  # fmt: skip
        part3 = with_overrides(base, duration=args.seeds_duration)
        sequential_vs_batch(part3, args.seeds)
        if args.profile:
            profile(base)
    except SsmrError as exc:
        print(f"bench_closed_loop: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    rc = main()
    if rc:  # exit only on failure, so `ssmr-mj bench` (runpy) goes on to the next script
        sys.exit(rc)
