"""``ssmr-mj sweep``: Monte-Carlo and grid studies of the controller, locally or on a Dask cluster.

A sweep file (``sweeps/README.md``) names a base scenario, fixed overrides, grid axes and random
draws; ``load_spec`` checks it, ``expand`` turns it into validated runs with stable ids, and
``run_sweep`` runs them in batches on the batch engine (``ssmr_mj.runner.run_batch``), here or on
Dask workers, writing every finished batch durably into the out folder so that a stopped sweep
resumes where it stopped.
"""

from .plan import Run, expand
from .spec import SweepError, SweepSpec, load_spec

__all__ = ["Run", "SweepError", "SweepSpec", "expand", "load_spec"]
