"""The kinematic law's command row (``controllers.laws.CMD_DTYPE``) and its two views.

- the record's fields are the columns ``CMD`` of the (N, N_CMD) float array, each column in
  exactly one field, and a value written through one view is read through the other;
- ``command_records`` refuses an array that is not a C-ordered float64 (N, N_CMD);
- in a closed loop, what the loop's kernels read by name (the log's ``q_tilde``, ``z``,
  ``Omega``, ``xi``, ``z_s``, ``phi``; the torque layer's held ``cross``; the held command
  s (omega, v_x)) is what the law wrote into the float columns, at every sample and tick.
"""

from __future__ import annotations

import numpy as np
import pytest

from ssmr_mj.batch import build_batch
from ssmr_mj.controllers.errors import ControllerError
from ssmr_mj.controllers.laws import CMD, CMD_DTYPE, CMD_START, N_CMD, command_records
from ssmr_mj.loop import ClosedLoop
from ssmr_mj.runlog import BatchLog
from ssmr_mj.scenario import load_scenario, with_overrides

_LOGGED = ("q_tilde", "z", "Omega", "xi", "z_s", "phi")


def _cols(name: str) -> list[int]:
    c = CMD[name]
    return [c] if isinstance(c, int) else list(range(N_CMD))[c]


def test_fields_are_the_columns() -> None:
    assert CMD_DTYPE.itemsize == 8 * N_CMD and list(CMD_DTYPE.names) == list(CMD)
    every = sorted(j for name in CMD for j in _cols(name))
    assert every == list(range(N_CMD))  # no gap, no overlap
    assert all(CMD_START[name] == _cols(name)[0] for name in CMD)
    out = np.arange(3.0 * N_CMD).reshape(3, N_CMD)
    rec = command_records(out)
    assert rec.shape == (3,) and np.shares_memory(rec, out)
    for name in CMD:
        got = rec[name].reshape(3, -1)
        assert np.array_equal(got, out[:, _cols(name)]), name
    rec[1]["cross"] = (-1.5, -2.5)
    rec["omega"][2] = 9.0
    assert out[1, CMD["cross"]].tolist() == [-1.5, -2.5] and out[2, CMD["omega"]] == 9.0


@pytest.mark.parametrize(
    "bad",
    [
        np.zeros((2, N_CMD - 1)),
        np.zeros((2, N_CMD), np.float32),
        np.zeros((N_CMD, 2)).T,
        np.zeros(N_CMD),
    ],
)
def test_command_records_refuses(bad: np.ndarray) -> None:
    with pytest.raises(ControllerError, match=rf"float64 \(N, {N_CMD}\), got"):
        command_records(bad)


class _Check:
    """At every tick and sample, the loop's by-name reads against the law's float columns."""

    def __init__(self) -> None:
        self.ticks = self.samples = 0
        self.bad: list[str] = []

    def on_tick(self, loop: ClosedLoop, k: int) -> None:
        st = loop.state
        a = st.active
        cmd = st.cmd[a]
        if not np.array_equal(st.cross[a], cmd[:, CMD["cross"]]):
            self.bad.append(f"cross at step {k}")
        raw = cmd[:, [CMD["omega"], CMD["v_x"]]]
        if not np.array_equal(st.eta_d[a], st.s[a, None] * raw):
            self.bad.append(f"eta_d at step {k}")
        self.ticks += 1

    def on_sample(self, loop: ClosedLoop, k: int, which: np.ndarray, row: int) -> None:
        sig, cmd = loop.log.signals, loop.state.cmd[which]
        for name in _LOGGED:
            got = sig[name][which, row].reshape(len(cmd), -1)
            if not np.array_equal(got, cmd[:, _cols(name)], equal_nan=True):
                self.bad.append(f"{name} at step {k}")
        self.samples += 1


@pytest.mark.parametrize("law", ["transverse", "kanayama"])
def test_loop_reads_what_the_law_wrote(law: str) -> None:
    name = "figure-eight" if law == "transverse" else "figure-eight-kanayama"
    base = with_overrides(load_scenario(name), duration=0.2, record=False)
    scenarios = [base, with_overrides(base, seed=3)]
    bp = build_batch(scenarios)
    log = BatchLog(bp.n, bp.n_samples, len(bp.bodies))
    check = _Check()
    loop = ClosedLoop(bp, log, observers=[check])
    loop.reset()
    st = loop.state
    assert st.cmd.shape == (2, N_CMD) and st.cmd_rec.dtype == CMD_DTYPE
    assert np.shares_memory(st.cmd, st.cmd_rec)
    loop.run()
    assert check.ticks >= 20 and check.samples >= 20 and st.active.all()
    assert check.bad == []
    # the law wrote a real command, not the loop's NaN fill
    assert np.isfinite(st.cmd[:, [CMD["omega"], CMD["v_x"]]]).all()


def test_row_columns_reads_a_packed_float_record_and_refuses_any_other() -> None:
    """The work rows' column counts (state, parameters, diagnostics) come from their records:
    the column of each field and the width, for packed float64 records only."""
    from ssmr_mj.controllers._checks import row_columns

    rec = np.dtype([("a", np.float64), ("b", np.float64, (3,)), ("c", np.float64, (2,))])
    assert row_columns(rec, "b", "c") == (1, 4, 6)
    view = np.zeros((2, 6)).view(rec).reshape(2)
    view["c"][1] = (7.0, 8.0)
    assert view.view(np.float64).reshape(2, 6)[1, 4:].tolist() == [7.0, 8.0]
    assert row_columns(CMD_DTYPE)[-1] == N_CMD
    for bad in (
        np.dtype([("a", np.float64), ("n", np.int64)]),  # not float
        np.dtype({"names": ["a", "b"], "formats": [np.float64, np.float64], "offsets": [0, 16]}),
    ):
        with pytest.raises(ControllerError):
            row_columns(bad)
    with pytest.raises(ControllerError, match="no field 'z'"):
        row_columns(rec, "z")
