"""Compile the numba kernels into the cache once, before the test suite (.ci/run).

Run: ``python tools/warm_kernels.py``. It imports whichever ``ssmr_mj`` comes first on the path
(``PYTHONPATH=. python tools/warm_kernels.py`` for the checkout; from another folder, the installed
package: numba caches a kernel by the path of its source file, so the two copies have caches of
their own). Each built-in scenario runs for a few ticks on its own plant, figure-eight also on the
ideal and unicycle plants and as a batch of two: that calls nearly every kernel the suite calls.

Why: on a fresh install every process that calls a kernel first compiles it (~40 s of CPU for a
MuJoCo run here). Under ``pytest -n 2`` both workers and the first command-line subprocesses would
each compile the same kernels at once; warmed first (the checkout and the installed copy in
parallel, one core each) they all load them from the cache in a fraction of a second. The test of
the first run's compile (tests/test_provenance.py) uses a cache of its own and still compiles.

Prints how long it took and how many kernels the cache holds, to stderr.
"""

from __future__ import annotations

import sys
import time


def main() -> int:
    t0 = time.perf_counter()
    import ssmr_mj
    from ssmr_mj.controllers import _jit
    from ssmr_mj.runner import run, run_batch
    from ssmr_mj.scenario import builtin_names, load_scenario, with_overrides

    short = {"duration": 0.1, "record": False}
    for name in builtin_names():
        run(with_overrides(load_scenario(name), **short))
    base = with_overrides(load_scenario("figure-eight"), **short)
    for plant in ("ideal", "unicycle"):
        run(with_overrides(base, plant=plant))
    run_batch([base, with_overrides(base, seed=1)])
    folder = _jit.cache_dir()
    n = len(list(folder.rglob("*.nbi"))) if folder is not None else 0
    where = ssmr_mj.__file__.rsplit("/", 2)[0]
    print(
        f"warm_kernels: {where} warmed in {time.perf_counter() - t0:.0f} s; {folder} holds "
        f"{n} cached kernels (of every copy warmed there)",
        file=sys.stderr,
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
