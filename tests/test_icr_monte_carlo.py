"""The Monte-Carlo ICR test (issue 10): 32 runs of 30 s through ``ssmr-mj sweep``, each with its
own friction, uniform in [0.2, 1] per wheel, constant (``sweeps/icr_constant_mu.toml``) or random
in time (``sweeps/icr_random_mu.toml``), from a random start (any heading, up to 1.5 m from the
reference's start per axis), with the limits that follow the online friction estimate. In every
run the ICR stays inside the wheelbase at every turning sample (icr_violation_fraction = 0, the
ICR margin >= 0), and no run diverges.

About 25 s on 2 cores (two batches of 16 robots); measured in the report, never asserted here.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
import pytest

from ssmr_mj.cli import main
from ssmr_mj.paths import sweeps_dir

SWEEPS = ("icr_constant_mu", "icr_random_mu")
WHEEL_KEYS = [f"friction.{w}.mu" for w in ("fl", "rl", "rr", "fr")]


@pytest.fixture(scope="module")
def rows(tmp_path_factory: pytest.TempPathFactory) -> dict[str, list[dict[str, Any]]]:
    out: dict[str, list[dict[str, Any]]] = {}
    for name in SWEEPS:
        d: Path = tmp_path_factory.mktemp(name)
        spec = sweeps_dir() / f"{name}.toml"
        rc = main(["sweep", str(spec), "--out", str(d), "--record", "none", "--no-figures"])
        assert rc == 0, f"ssmr-mj sweep {name} exited {rc}"
        out[name] = pq.read_table(d / "results.parquet").to_pylist()
    return out


def test_32_runs_of_30_s_with_the_friction_and_starts_asked_for(rows):
    assert sum(len(r) for r in rows.values()) == 32
    every = [r for rs in rows.values() for r in rs]
    for r in every:
        assert r["duration_s"] == 30.0 and not r["diverged"], r["reason"]
        assert r["plant"] == "mujoco" and r["a_max_from"] == "estimate"
        assert -math.pi <= r["initial.q[0]"] <= math.pi
        assert abs(r["initial.q[1]"]) <= 1.5 and abs(r["initial.q[2]"] - 0.7) <= 1.5
        assert 0.2 <= r["mu_low"]
    headings = [r["initial.q[0]"] for r in every]
    assert min(headings) < -2.5 and max(headings) > 2.5  # any heading, really
    for r in rows["icr_constant_mu"]:  # each wheel its own constant mu in [0.2, 1]
        mus = [r[k] for k in WHEEL_KEYS]
        assert all(0.2 <= m <= 1.0 for m in mus) and len(set(mus)) == 4
        assert r["mu_low"] == min(mus)
    lows = [r["mu_low"] for r in rows["icr_constant_mu"]]
    assert min(lows) < 0.3  # some runs have a wheel near the bottom of the range
    for r in rows["icr_random_mu"]:  # a random mu_i(t) inside (0.2, 1) for each wheel
        assert r["mu_low"] > 0.2


@pytest.mark.parametrize("name", SWEEPS)
def test_the_icr_stays_inside_in_every_run(rows, name):
    for r in rows[name]:
        assert r["icr_samples"] > 0.5 * r["samples"], "the run hardly turns"
        assert r["icr_violation_fraction"] == 0.0, (r["run_id"], r["p_ix_min"], r["p_ix_max"])
        assert r["icr_margin"] >= 0.0
