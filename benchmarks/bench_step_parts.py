"""Where the closed loop's time goes, N = 1, measured in place: each part's calls timed inside
real runs, against the exact replay of the same run through ``mujoco.mj_step`` and through a raw
``Batch.step``.

Run: ``python benchmarks/bench_step_parts.py [--scenario NAME] [--duration S] [--rounds R]``
(a scenario on the MuJoCo plant; default ``figure-eight``, 10 s, 6 rounds: about 15 s).

A part's call in a run costs more than the same call repeated on its own (``timeit``): between
two calls of a kernel the MuJoCo step and the other parts run, so its arrays and code are no
longer in the caches; timed on their own, the parts explain only about half of the loop's cost
beyond its physics. Here every part is wrapped (a timer around the call, about 0.1 us of it) in
``rounds`` runs of the scenario, and each call's time is the minimum over the rounds of that same
call (the same physics state every round: a run is bit-identical), which a burst of another
process's load on a shared machine hardly moves. Printed: us per physics step, us per call, calls
per run. The timers add about 0.1-0.2 us to each wrapped call and to every part around it (the
whole tick's figure carries some 20 of them per physics step): read the parts against each other
and against the replays, not the tick's total against ``bench_closed_loop.py``.

The replays drive the run's own trajectory (checked bit for bit at the end), timed per step the
same way: ``mj_step`` on the batch's MjData (the benchmark's "exact replay") and the plant's raw
``Batch.step`` (stage ``mjSTAGE_VEL``, as the plant calls it), without and with the plant's
after-step kernel; their difference is what stepping through ``mujoco.batch`` costs at N = 1.
A fourth replay steps the MjData the way a plant on its own MjData would have to, to keep the
batch's contract (the state row is the truth, written by the loop and read back; positions and
velocities current after each step for the next measurement): ``mj_setState``, ``mj_step2``,
``mj_step1``, ``mj_getState``, and one more ``mj_step1`` after a friction change. Its four calls
from Python cost more than ``mujoco.batch``'s one, which is why the plant keeps the batch at N = 1.

A run of one robot with a built-in torque layer steps each tick in one native call
(``ssmr_mj/plant/native.py``): its physics are then the ``plant.step_native`` lines, and the
torque layer's parts are timed once a tick (step 0's, before the call), the others run inside it.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np

# this checkout's package, before an installed one (the loop measured is the one beside this file)
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from ssmr_mj.batch import build_batch
from ssmr_mj.errors import SimulationError
from ssmr_mj.loop import ClosedLoop
from ssmr_mj.model import RobotIds, load_model
from ssmr_mj.plant import MujocoBatchPlant
from ssmr_mj.plant.kernels import _L_CTRL, _VEL
from ssmr_mj.runlog import BatchLog
from ssmr_mj.scenario import Scenario, load_scenario, resolve_scene, with_overrides

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_closed_loop import Inputs, plant_inputs

_clock = time.perf_counter_ns
_STATE = mujoco.mjtState.mjSTATE_INTEGRATION  # mujoco.batch's state row
#: A plant on its own MjData with mujoco.batch's contract (the state row is the truth, positions
#: and velocities current after a step): the row set before, read after, step2 then step1.
_ONE_DATA = "one MjData: setState, step2, step1, getState"
_DATA_REPLAYS = ("mj_step", _ONE_DATA)

# (label, owner, attribute): owner "loop", "plant" or a part of the loop's ``p``
_LOOP_PARTS = (
    ("loop.step (a control tick, all of it)", "loop", "step"),
    ("  control_tick", "loop", "control_tick"),
    ("    terrain.mu", "terrain", "mu"),
    ("    plant.wheel_contact_xy", "plant", "wheel_contact_xy"),
    ("    plant.set_friction", "plant", "set_friction"),
    ("    friction.tick", "friction", "tick"),
    ("    reference.sample", "reference", "sample"),
    ("    law.compute", "law", "compute"),
    ("    shape_commands (bound)", "loop", "_shape"),
    ("    law.advance", "law", "advance"),
    ("  measure (before a logged tick)", "loop", "measure"),
    ("  _sample (record, observers)", "loop", "_sample"),
    ("  _sync (clock, failures)", "loop", "_sync"),
    ("  torque layer (bound kernel)", "loop", "_layer_step"),
    ("  drive: split to wheels (bound)", "loop", "_drive"),
    ("  friction estimate step (bound)", "loop", "_estimate_step"),
    ("  saturation count (bound)", "loop", "_count_saturated"),
    ("  plant.step_native (a tick's physics steps in one call)", "plant", "step_native"),
    ("    native call (the callback installed)", "native", "run"),
    ("  plant.step", "plant", "step"),
    ("    raw Batch.step", "plant", "_raw_step"),
    ("    after-step kernel (bound)", "plant", "_after_step"),
)


def _wrap(obj: object, attr: str, out: list[int]) -> None:
    """Replace obj.attr (on the instance) by a timed call appending its wall time [ns] to out."""
    f = getattr(obj, attr)

    def timed(*args: object, **kwargs: object) -> object:
        t0 = _clock()
        r = f(*args, **kwargs)
        out.append(_clock() - t0)
        return r

    setattr(obj, attr, timed)


def loop_parts(sc: Scenario, rounds: int) -> dict[str, np.ndarray]:
    """Per label, (rounds, calls) wall times [ns] of each call of that part in each run."""
    runs: dict[str, list[list[int]]] = {label: [] for label, _, _ in _LOOP_PARTS}
    finals = set()
    for _ in range(rounds):
        bp = build_batch([sc])
        loop = ClosedLoop(bp, BatchLog(bp.n, bp.n_samples, len(bp.bodies)))
        loop.reset()  # binds the per-step calls: wrapped after it
        for label, owner, attr in _LOOP_PARTS:
            obj = (
                loop if owner == "loop" else loop._native if owner == "native"
                else getattr(loop.p, owner)
            )  # fmt: skip
            times: list[int] = []
            runs[label].append(times)
            if obj is not None and getattr(obj, attr, None) is not None:
                _wrap(obj, attr, times)
        while loop.step():
            pass
        finals.add(bp.plant.q.tobytes())
    if len(finals) != 1:
        raise SimulationError("bench: the runs were not bit-identical")
    return {k: np.array(v) for k, v in runs.items()}


def replays(sc: Scenario, inp: Inputs, rounds: int) -> dict[str, np.ndarray]:
    """Per replay, (rounds, steps) wall times [ns] of each physics step (the torque write in it)."""
    m = load_model(resolve_scene(sc))
    ids = RobotIds.resolve(m)
    tau = np.repeat(0.5 * inp.torques, 2, axis=2)
    steps, kc, geoms = inp.torques.shape[0] - 1, inp.k_ctrl, ids.wheel_geoms
    out: dict[str, list[np.ndarray]] = {}
    for _ in range(rounds):
        for name in (*_DATA_REPLAYS, "raw Batch.step", "raw Batch.step + after-step kernel"):
            plant = MujocoBatchPlant(m, n=1)
            plant.reset(np.asarray(sc.initial.q, float)[None])
            b = plant.batch
            d, mm = b.get_data(0), b.get_model(0)
            raw, after = plant._raw_step, plant._after_step
            ctrl, fr = b.bind("ctrl"), b.expand("geom_friction")
            wall = np.empty(steps, dtype=np.int64)
            step: Callable[[int], object]
            row = b.state[0].copy()  # the batch's state row (mjSTATE_INTEGRATION)
            c0 = int(plant._lay[_L_CTRL])  # where ctrl sits in it (the plant's own layout)
            fresh = [True]  # the position stage is current (False after a friction change)
            if name == "mj_step":

                def step(k: int, d=d, mm=mm) -> object:  # type: ignore[no-untyped-def]
                    d.ctrl[ids.ctrl] = tau[k, 0]
                    return mujoco.mj_step(mm, d)
            elif name == _ONE_DATA:

                def step(k: int, d=d, mm=mm, row=row, c0=c0, fresh=fresh) -> object:  # type: ignore[no-untyped-def]
                    row[c0 + ids.ctrl] = tau[k, 0]
                    mujoco.mj_setState(mm, d, row, _STATE)
                    if not fresh[0]:
                        mujoco.mj_step1(mm, d)
                        fresh[0] = True
                    mujoco.mj_step2(mm, d)
                    mujoco.mj_step1(mm, d)  # positions and velocities current, as mjSTAGE_VEL
                    return mujoco.mj_getState(mm, d, row, _STATE)
            else:
                with_after = name.endswith("kernel")

                def step(k: int, raw=raw, after=after, ctrl=ctrl, w=with_after) -> object:  # type: ignore[no-untyped-def]
                    ctrl[:, ids.ctrl] = tau[k]
                    raw(None, 1, _VEL)
                    return after() if w else None

            for k in range(steps):
                if k % kc == 0:
                    if name in _DATA_REPLAYS:
                        mm.geom_friction[geoms, 0] = inp.friction[k // kc, 0]
                        fresh[0] = False
                    else:
                        fr[:, geoms, 0] = inp.friction[k // kc]
                t0 = _clock()
                step(k)
                wall[k] = _clock() - t0
            final = np.concatenate([d.qpos, d.qvel]) if name in _DATA_REPLAYS else None
            if final is None:
                final = np.concatenate([b.bind("qpos"), b.bind("qvel")], axis=1)[0]
            if final.tobytes() != inp.final[0].tobytes():
                raise SimulationError(f"bench: the {name} replay did not reproduce the run")
            out.setdefault(name, []).append(wall)
    return {k: np.array(v) for k, v in out.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="figure-eight")
    ap.add_argument("--duration", type=float, default=10.0, help="simulated time [s]")
    ap.add_argument("--rounds", type=int, default=6)
    a = ap.parse_args()
    sc = with_overrides(load_scenario(a.scenario), record=False, duration=a.duration)
    if sc.plant.kind != "mujoco":  # (the scenario says it: no batch built to find out)
        sys.exit(f"bench_step_parts: scenario {a.scenario!r} is not on the MuJoCo plant")
    inp = plant_inputs([sc])
    steps = inp.torques.shape[0] - 1
    parts = loop_parts(sc, a.rounds)
    reps = replays(sc, inp, a.rounds)
    print(
        f"{sc.name}, {steps} physics steps, N = 1: each call's minimum over {a.rounds} runs "
        "(us per physics step, us per call)"
    )
    for label, t in (*parts.items(), *(("replay: " + k, v) for k, v in reps.items())):
        if t.size == 0:
            continue
        m = t.min(axis=0)
        print(f"   {label:<54} {m.sum() / steps / 1e3:7.2f}  {m.mean() / 1e3:7.2f}  x{m.size}")


if __name__ == "__main__":
    main()
