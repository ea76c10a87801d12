"""Cost of the sweep's machinery: ``ssmr-mj sweep`` against the batch engine on the same scenarios.

Run: ``python benchmarks/bench_sweep.py [--runs 64] [--duration 60] [--plant mujoco] [--quick]
[--no-cli] [--no-dask] [--no-outputs]``. ``--quick`` is 16 runs x 3 s without the ``ssmr-mj run``
calls, Dask and the sweep with outputs (seconds instead of half an hour; what ``ssmr-mj bench``
runs by default): noisier than the full run, and its short runs weigh the sweep's fixed costs
(planning, exporting, writing the results) more, which raises the overhead ratio. The target is
marked ok or MISSED.

The study: the paper scenario (``figure-eight``) with a random initial heading, N samples. Timed,
in one process, one after the other (printed side by side, as ratios of this one measurement):

- ``run_batch``: the N scenarios of the sweep (``expand``) run directly on the batch engine,
  ``ssmr_mj.runner.run_batch``, in the batches the sweep makes (the reference);
- ``sweep local``: ``run_sweep`` of the same file on this machine, ``--record none --no-figures``:
  expanding and validating the spec, exporting every scenario, the batches, the durable parts and
  the results. Target: at most 1.25x the reference;
- ``machinery alone``: the same sweep with ``run_batch`` replaced by the results computed above
  (handed back at once): what the sweep itself costs, free of the machine's noise;
- ``sweep local, outputs``: the same with the default outputs (summary, figures, the recording
  with the worst run run again);
- ``sweep dask local:2``: on a ``distributed.LocalCluster`` of 2 worker processes started by the
  sweep (the start is counted);
- ``ssmr-mj run x N``: N sequential ``ssmr-mj run`` calls of the exported scenarios
  (``--no-record --no-figures``), each a new process, as a user without the sweep would.

The reference and the sweep are timed twice, alternating, the faster kept. Runs per minute
are given for each. Timings on a shared 2-core machine vary by tens of percent.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# a benchmark measures the checkout it is in, even where another ssmr-mj is installed
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from ssmr_mj.sweep import engine, expand, load_spec
from ssmr_mj.sweep.execute import LocalExecutor, make_batches
from ssmr_mj.sweep.run import run_sweep

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _targets import target

SPEC = """\
base = "figure-eight"
name = "bench"
samples = {runs}
seed = 1
[set]
duration = {duration}
"plant.kind" = "{plant}"
"recording.enabled" = false
[random]
"initial.q[0]" = {{ uniform = [-3.141592653589793, 3.141592653589793] }}
"""


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=int, default=64)
    p.add_argument("--duration", type=float, default=60.0)
    p.add_argument("--plant", default="mujoco", choices=["mujoco", "ideal", "unicycle"])
    p.add_argument(
        "--quick",
        action="store_true",
        help="16 runs x 3 s, without the ssmr-mj run calls, Dask and outputs (seconds; noisier)",
    )
    p.add_argument("--no-outputs", action="store_true", help="skip the sweep with its outputs")
    p.add_argument("--no-cli", action="store_true", help="skip the sequential ssmr-mj run calls")
    p.add_argument("--no-dask", action="store_true", help="skip the Dask LocalCluster")
    args = p.parse_args(argv)
    if args.quick:
        args.runs, args.duration = 16, 3.0
        args.no_cli = args.no_dask = args.no_outputs = True
        print("quick: 16 short runs, so these figures are noisier than the full run's")
    shim = engine.run_batch is not getattr(engine.runner, "run_batch", None)
    print(
        f"sweep of {args.runs} {args.plant} runs x {args.duration:g} s "
        f"(batch engine: {'SHIM, runner.run one after the other' if shim else 'run_batch'})"
    )
    tmp = Path(tempfile.mkdtemp(prefix="bench_sweep_"))
    try:
        spec_path = tmp / "bench.toml"
        spec_path.write_text(SPEC.format(runs=args.runs, duration=args.duration, plant=args.plant))
        runs = expand(load_spec(spec_path))
        batches, _ = make_batches(runs, batch_size=None, workers=1, memory=LocalExecutor().memory())
        sizes = [len(b.runs) for b in batches]
        engine.run_batch([runs[0].scenario])  # warm-up: imports, numba caches, model compile

        def direct() -> None:
            for b in batches:
                engine.run_batch(b.scenarios)

        quiet = {"echo": lambda s: None}

        def sweep_local(k: int) -> None:
            shutil.rmtree(tmp / f"a{k}", ignore_errors=True)
            run_sweep(spec_path, out=tmp / f"a{k}", record="none", figures=False, **quiet)

        # the reference and the sweep alternate, twice; the faster of each pair is kept (a
        # shared machine's load comes and goes)
        t_direct, t_sweep = [], []
        for k in range(2):
            t_direct.append(_timed(direct))
            t_sweep.append(_timed(lambda k=k: sweep_local(k)))
        rows: list[tuple[str, float]] = [("run_batch", min(t_direct))]
        rows.append(("sweep local", min(t_sweep)))
        # the machinery alone: the same sweep with the engine's results handed back at once
        results = {}
        for b in batches:
            results.update(zip(b.run_ids, engine.run_batch(b.scenarios), strict=True))
        real = engine.run_batch
        by_name = {r.scenario.name: results[r.run_id] for r in runs}
        engine.run_batch = lambda scs, **kw: [by_name[s.name] for s in scs]
        try:
            machinery = _timed(lambda: sweep_local(9))
        finally:
            engine.run_batch = real
        if not args.no_outputs:
            rows.append(
                (
                    "sweep local, outputs",
                    _timed(lambda: run_sweep(spec_path, out=tmp / "b", **quiet)),
                )
            )
        if not args.no_dask:
            rows.append(
                (
                    "sweep dask local:2",
                    _timed(
                        lambda: run_sweep(
                            spec_path,
                            out=tmp / "c",
                            dask="local:2",
                            record="none",
                            figures=False,
                            **quiet,
                        )
                    ),
                )
            )
        if not args.no_cli:
            exe = [sys.executable, "-m", "ssmr_mj.cli", "run"]
            env = {**os.environ, "CI": "1"}

            def cli() -> None:
                for r in runs:
                    scenario = tmp / "a0" / "scenarios" / f"{r.run_id}.toml"
                    subprocess.run(
                        [*exe, str(scenario), "--out", str(tmp / "cli"), "--no-record",
                         "--no-figures"],
                        check=False, capture_output=True, env=env,
                    )  # fmt: skip

            rows.append((f"ssmr-mj run x {args.runs}", _timed(cli)))
        ref = rows[0][1]
        print(f"batches: {len(sizes)} of {sizes}")
        print(f"{'':26s} {'wall [s]':>9s} {'x run_batch':>12s} {'runs/min':>9s}")
        for name, wall in rows:
            print(f"{name:26s} {wall:9.2f} {wall / ref:12.3f} {60.0 * args.runs / wall:9.1f}")
        overhead = rows[1][1] / ref
        print(f"machinery overhead: {overhead:.3f}x "
              f"{target('sweep local / run_batch', overhead, '<=', 1.25, 'x')}")  # fmt: skip
        print(
            f"machinery alone (engine results handed back at once): {machinery:.3f} s, "
            f"{1000 * machinery / args.runs:.1f} ms per run"
        )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
