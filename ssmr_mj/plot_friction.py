"""The figure of the limits that follow friction: ``friction_limit.png`` (``ssmr_mj.plots``).

Two panels over simulation time t [s]:

- friction [-]: each wheel's true mu_i (thin, the wheel colours of the other figures), the online
  estimate mu_hat (thick), and the friction the limits were read at (``mu_limit``: mu_hat in
  estimate mode, the lowest true mu_i in oracle mode; absent in fixed mode), with the paper's
  lowest friction 0.4 (where the fixed limits are read) dotted;
- the limit [m/s^2]: a_max(t) the scaling held the commands to, and the measured |v_x omega|.

Built on the Agg canvas like every figure of ``ssmr_mj.plots`` (headless, same bytes for the same
log).
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from .icr_boundary import PAPER_MU_LOW
from .plant_base import WHEELS
from .plot_base import WHEEL_COLORS, has_finite, legend_beside, new_figure
from .runlog import RunLog

__all__ = ["CAPTION", "friction_limit_figure", "has_friction_limit"]

CAPTION = "Friction estimate and the limit that follows it"


def has_friction_limit(log: RunLog) -> bool:
    """Whether the log has an estimate or a limit to draw (finite mu_hat or a_max)."""
    return any(has_finite(log, name) for name in ("mu_hat", "a_max"))


def friction_limit_figure(log: RunLog, title: str = CAPTION) -> Figure:
    """The two panels (module docstring); NaN samples stay gaps."""
    fig = new_figure((8.6, 5.2), bottom=0.1, top=0.92, hspace=0.15)
    ax_mu, ax_a = fig.subplots(2, 1, sharex=True)
    t = log["t"]
    sig = log.signals
    nan = np.full(log.n, np.nan)
    if "mu" in sig:
        for i, w in enumerate(WHEELS):
            ax_mu.plot(t, sig["mu"][:, i], color=WHEEL_COLORS[i], linewidth=0.8,
                       label=f"$\\mu_{i + 1}$ ({w}), true")  # fmt: skip
    ax_mu.plot(t, sig.get("mu_hat", nan), color="#1f77b4", linewidth=2.0,
               label=r"$\hat\mu$, estimate")  # fmt: skip
    if "mu_limit" in sig and np.any(np.isfinite(sig["mu_limit"])):
        ax_mu.plot(t, sig["mu_limit"], color="k", linestyle="--", linewidth=1.0,
                   label=r"$\mu$ the limits used")  # fmt: skip
    ax_mu.axhline(PAPER_MU_LOW, color="0.45", linestyle=":", linewidth=1.0,
                  label=f"$\\mu$ = {PAPER_MU_LOW} (fixed limits)")  # fmt: skip
    ax_mu.set_ylabel(r"friction $\mu$ [-]")
    ax_mu.set_ylim(bottom=0.0)
    ax_mu.grid(True, alpha=0.3)
    legend_beside(ax_mu, fontsize="x-small")
    ax_a.plot(t, sig.get("a_max", nan), color="#d62728", linewidth=2.0,
              label=r"$a_{max}(t)$ [m/s$^2$]")  # fmt: skip
    if "eta" in sig:
        vxw = np.abs(sig["eta"][:, 0] * sig["eta"][:, 1])
        ax_a.plot(t, vxw, color="#1f77b4", linewidth=0.9, label=r"$|v_x \omega|$ [m/s$^2$]")
    ax_a.set_ylabel(r"limit on $|v_x \omega|$ [m/s$^2$]")
    ax_a.set_xlabel("t [s]")
    ax_a.grid(True, alpha=0.3)
    legend_beside(ax_a, fontsize="x-small")
    m = log.meta
    run = ", ".join(str(m[k]) for k in ("scenario", "plant", "a_max_from") if m.get(k))
    ax_mu.set_title(title + (f"  [{run}]" if run else ""), fontsize="medium")
    return fig
