"""The first run after an install: how long the kernels take to compile, and what the run reports.

Run: ``python benchmarks/bench_first_run.py [--plant mujoco] [--duration 60]``.

Two ``ssmr-mj run figure-eight --no-record --no-figures`` processes on one new, empty numba cache
folder (``NUMBA_CACHE_DIR``): the first compiles every kernel it uses (the figure behind
``controllers._jit.COMPILE_ESTIMATE``, the "about 40-60 s" the run prints before it compiles), the
second loads them from the cache. Printed for each: the process's wall time, ``compile_s``,
``wall_s`` and ``real_time_factor`` from its metrics.json. With the compile kept out of
``wall_s``, the two real-time factors should agree within the machine's noise (issue 16 measured
6.4 cold against 68 warm before). Timings on a shared 2-core machine vary by tens of percent.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _run(cache: Path, out: Path, plant: str, duration: float) -> tuple[float, dict, str]:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "CI": "1"}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    flags = ["--plant", plant, "--duration", str(duration), "--no-record", "--no-figures"]
    cmd = [sys.executable, "-m", "ssmr_mj.cli", "run", "figure-eight", *flags, "--out", str(out)]
    t0 = time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT)
    total = time.perf_counter() - t0
    if res.returncode != 0:
        raise SystemExit(f"bench_first_run: the run failed: {res.stderr.strip()}")
    return total, json.loads((out / "metrics.json").read_text()), res.stdout


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plant", default="mujoco", choices=["mujoco", "ideal", "unicycle"])
    ap.add_argument("--duration", type=float, default=60.0, help="simulated time [s]")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="ssmr-mj-bench-first-") as tmp:
        cache = Path(tmp) / "cache"
        rows = []
        for name in ("first (empty cache)", "second (cached)"):
            total, m, stdout = _run(cache, Path(tmp) / name.split()[0], args.plant, args.duration)
            said = "compiling the numba kernels" in stdout
            rows.append((name, total, m, said))
    print(f"figure-eight, {args.plant} plant, {args.duration:g} s simulated")
    print(f"{'run':22s} {'process':>9s} {'compile_s':>10s} {'wall_s':>8s} {'rtf':>7s}  said")
    for name, total, m, said in rows:
        print(
            f"{name:22s} {total:8.1f}s {m['compile_s']:9.2f}s {m['wall_s']:7.2f}s "
            f"{m['real_time_factor']:7.1f}  {'compiling' if said else '-'}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
