"""Cost of the closed loop: the paper scenario through the runner vs bare stepping of its plant.

Run: ``python benchmarks/bench_closed_loop.py [--scenario NAME] [--duration S] [--profile]
[--top N]``.

For the MuJoCo plant and for the ideal plant (the paper's model), in the same process:

- ``closed loop``: ``ssmr_mj.runner.run`` on the scenario (default ``figure-eight``, its 60 s),
  recording off: reference, kinematic law, scaling, friction schedules, torque layer (MuJoCo),
  logging and metrics, plus building the plant (one model compile);
- ``bare``: the same plant stepped over the same number of physics steps with nothing else: for
  MuJoCo ``mujoco.mj_step(model, data)`` in a Python loop on the same compiled scene from its
  ``home`` keyframe with constant wheel torques (a gentle left turn, so the contacts are active);
  for the ideal plant ``IdealPlant.step()`` under a constant velocity command.

Printed: both wall times [s], microseconds per physics step, their ratio, and the closed loop's
real-time factor (simulated / wall time). With ``--profile`` the MuJoCo closed loop runs once more
under cProfile and the top N functions by own time (``tottime``) and by cumulative time are
printed: where the time goes. Timings on a shared machine vary by tens of percent between runs.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import math
import pstats
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

try:  # run as a script from a source checkout without installing the package
    import ssmr_mj  # noqa: F401
except ModuleNotFoundError:  # pragma: no cover
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from ssmr_mj.errors import InputError, SimulationError, SsmrError
from ssmr_mj.ideal import IdealPlant
from ssmr_mj.model import RobotIds, load_model
from ssmr_mj.runner import RunResult, run
from ssmr_mj.scenario import Scenario, load_scenario, resolve_scene, with_overrides

TAU_L, TAU_R = 1.0, 2.0  # bare MuJoCo loop: constant side torques [N m], a gentle left turn
OMEGA, V_X = 0.5, 0.3  # bare ideal loop: constant command (omega [rad/s], v_x [m/s]), body frame


def closed_loop(sc: Scenario) -> tuple[float, RunResult]:
    """Wall time [s] of ``run(sc)`` and its result; a diverged run is an error here."""
    t0 = time.perf_counter()
    result = run(sc)
    wall = time.perf_counter() - t0
    if result.diverged:
        raise SimulationError(f"bench: the closed loop diverged: {result.reason}")
    return wall, result


def bare_mujoco(sc: Scenario, steps: int) -> float:
    """Wall time [s] of ``steps`` bare mj_step calls on the scenario's compiled scene."""
    m = load_model(resolve_scene(sc))
    d = mujoco.MjData(m)
    ids = RobotIds.resolve(m)
    mujoco.mj_resetDataKeyframe(m, d, ids.home_key)
    d.ctrl[ids.ctrl] = (TAU_L / 2, TAU_L / 2, TAU_R / 2, TAU_R / 2)
    mujoco.mj_forward(m, d)
    step = mujoco.mj_step
    t0 = time.perf_counter()
    for _ in range(steps):
        step(m, d)
    wall = time.perf_counter() - t0
    if not np.all(np.isfinite(d.qpos)):
        raise SimulationError("bench: the bare mj_step loop diverged")
    return wall


def bare_ideal(sc: Scenario, steps: int) -> float:
    """Wall time [s] of ``steps`` IdealPlant.step() calls under a constant command."""
    plant = IdealPlant.from_model(load_model(resolve_scene(sc)))
    plant.reset(np.asarray(sc.initial.q, dtype=float))
    plant.set_velocity(OMEGA, V_X)
    step = plant.step
    t0 = time.perf_counter()
    for _ in range(steps):
        step()
    return time.perf_counter() - t0


def report(label: str, loop_wall: float, bare_wall: float, steps: int, sim_s: float) -> None:
    """Print one plant's line pair: wall times, us/step, ratio, real-time factor."""
    us_loop, us_bare = loop_wall / steps * 1e6, bare_wall / steps * 1e6
    print(f"{label}: {steps} physics steps ({sim_s:g} s simulated)")
    print(
        f"  {'closed loop (runner.run)':<28} {loop_wall:8.2f} s {us_loop:9.1f} us/step "
        f"{sim_s / loop_wall:7.2f} x real time"
    )
    print(
        f"  {'bare stepping':<28} {bare_wall:8.2f} s {us_bare:9.1f} us/step "
        f"{sim_s / bare_wall:7.2f} x real time"
    )
    print(f"  ratio closed loop / bare: {loop_wall / bare_wall:.1f}")


def profile(sc: Scenario, top: int) -> None:
    """Run ``sc`` under cProfile and print the top functions by own and cumulative time."""
    prof = cProfile.Profile()
    prof.enable()
    run(sc)
    prof.disable()
    for key, title in (("tottime", "own time"), ("cumulative", "cumulative time")):
        buf = io.StringIO()
        stats = pstats.Stats(prof, stream=buf).strip_dirs().sort_stats(key)
        stats.print_stats(top)
        lines = buf.getvalue().splitlines()
        start = next(i for i, ln in enumerate(lines) if ln.lstrip().startswith("ncalls"))
        print(f"profile of the MuJoCo closed loop, top {top} by {title}:")
        print("\n".join(ln for ln in lines[start:] if ln.strip()))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="figure-eight", help="built-in name or file")
    ap.add_argument("--duration", type=float, help="simulated time [s] (default: the scenario's)")
    ap.add_argument("--profile", action="store_true", help="also profile the MuJoCo closed loop")
    ap.add_argument("--top", type=int, default=10, help="functions printed by --profile")
    args = ap.parse_args(argv)
    try:
        if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
            raise InputError(f"--duration: must be a finite number > 0, got {args.duration}")
        if args.top < 1:
            raise InputError(f"--top: must be >= 1, got {args.top}")
        base = load_scenario(args.scenario)
        for kind, bare in (("mujoco", bare_mujoco), ("ideal", bare_ideal)):
            sc = with_overrides(base, plant=kind, duration=args.duration, record=False)
            loop_wall, result = closed_loop(sc)
            steps = int(result.metrics["steps"])
            bare_wall = bare(sc, steps)
            report(
                f"{sc.name} on the {kind} plant",
                loop_wall,
                bare_wall,
                steps,
                float(result.metrics["duration_s"]),
            )
        if args.profile:
            profile(
                with_overrides(base, plant="mujoco", duration=args.duration, record=False), args.top
            )
    except SsmrError as exc:
        print(f"bench_closed_loop: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    rc = main()
    if rc:  # exit only on failure, so `ssmr-mj bench` (runpy) goes on to the next script
        sys.exit(rc)
