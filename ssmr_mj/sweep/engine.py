"""The sweep's one door to the batch engine: ``run_batch``, what a batch must share, its memory.

``ssmr_mj.runner.run_batch(scenarios, *, progress=None, nthread=0) -> list[RunResult]`` runs N
scenarios as one batch; the robots of a batch must share the scene, the plant kind, the law kind,
the torque-layer kind (on the MuJoCo plant), the rates and the duration (``batch_key``, the
batch's own), and a batch whose log does not fit in memory is refused before it starts
(``ssmr_mj.runlog.check_memory``). The sweep sizes its batches with ``max_batch_for_memory`` so
that none is refused.
"""

from __future__ import annotations

from collections.abc import Sequence

from .. import batch, runlog, runner
from ..model import load_model
from ..scenario import Scenario, resolve_scene

__all__ = ["batch_key", "max_batch_for_memory", "run_batch"]

run_batch = runner.run_batch
batch_key = batch.batch_key


def _bytes_per_robot(sc: Scenario) -> int:
    """Bytes of one robot's log: its samples (``ssmr_mj.batch.log_samples``) and, on MuJoCo, the
    poses of all the model's bodies but the world body (an upper bound of those logged)."""
    model = load_model(resolve_scene(sc))
    dt = float(model.opt.timestep)
    k_log = max(1, round(sc.rates.log_dt / dt))  # the batch refuses a log_dt of no whole steps
    n_bodies = int(model.nbody) - 1 if sc.plant.kind == "mujoco" else 0
    return int(runlog.BatchLog.nbytes(1, batch.log_samples(sc.duration, dt, k_log), n_bodies))


def max_batch_for_memory(
    scenarios: Sequence[Scenario], memory: int | None = None, fraction: float = 0.5
) -> int:
    """The most robots of these scenarios one batch may hold so that its log takes at most
    ``fraction`` of ``memory`` [bytes] (default: the memory available now); at least 1.

    Half, not the engine's refusal threshold (``runlog.MEMORY_FRACTION``): the results of a batch
    are copied out of its log while the log is still held.
    """
    if not scenarios:
        return 1
    one_each = {batch_key(sc): sc for sc in scenarios}  # the robots of one key log alike
    per = max(_bytes_per_robot(sc) for sc in one_each.values())
    mem = runlog.available_memory() if memory is None else int(memory)
    return max(1, int(fraction * mem) // max(per, 1))
