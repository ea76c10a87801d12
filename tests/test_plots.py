"""Figures: the captions' signals and line styles plotted from the log's data, files written and not
blank, the unicycle/SSMR choice, the comparison overlay, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.image import imread
from synthetic import circle_log

from ssmr_mj.errors import InputError
from ssmr_mj.metrics import ICR_OMEGA_MIN
from ssmr_mj.plots import (
    CAPTIONS,
    COMPARE_PANELS,
    STYLES,
    compare_figure,
    compare_plants,
    figure,
    figure_names,
    paper_figures,
)
from ssmr_mj.runlog import RunLog


@pytest.fixture(scope="module")
def log() -> RunLog:
    lg = circle_log(duration=3.0, dt=0.02, with_bodies=False)
    lg.signals["p_ix"][:5] = np.nan  # as at rest: NaN must not break a figure
    lg.signals["eta"][20:30, 0] = 0.05  # barely turning: fig. 6 must leave p_Ix out there
    return lg


def _assert_not_blank(path) -> None:
    img = imread(path)
    assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 400
    rgb = img[..., :3].reshape(-1, 3)
    assert rgb.std() > 0.05  # not a uniform canvas
    colours = np.unique((rgb * 255).round().astype(np.uint8), axis=0)
    assert len(colours) >= 8  # lines, text, grid in several colours
    # at least three clearly chromatic (non-grey) colours: the coloured signal lines
    sat = colours.max(axis=1).astype(int) - colours.min(axis=1).astype(int)
    assert (sat > 100).sum() >= 3


def _lines(fig, ax_index: int = 0):
    return [ln for ln in fig.axes[ax_index].get_lines() if not ln.get_label().startswith("_")]


def test_fig3_errors_signals_and_styles(log):
    fig = figure(log, "fig3_errors")
    lines = _lines(fig)[:3]
    assert [ln.get_linestyle() for ln in lines] == list(STYLES)  # (—), (---), (-.-)
    for i, ln in enumerate(lines):
        np.testing.assert_array_equal(ln.get_xdata(), log["t"])
        np.testing.assert_array_equal(ln.get_ydata(), log["err"][:, i])
    labels = [ln.get_label() for ln in lines]
    assert "[rad]" in labels[0] and "[m]" in labels[1] and "[m]" in labels[2]
    assert fig.axes[0].get_legend() is not None
    assert fig.axes[0].get_xlabel() == "t [s]"
    assert fig.axes[0].get_title().startswith(CAPTIONS["fig3_errors"])


def test_fig4_and_fig8_velocities(log):
    f4 = figure(log, "fig4_velocities")
    lines = _lines(f4)
    assert [ln.get_linestyle() for ln in lines[:3]] == list(STYLES)
    for i in range(3):
        np.testing.assert_array_equal(lines[i].get_ydata(), log["eta"][:, i])
    # commanded beside measured, dotted
    np.testing.assert_array_equal(lines[3].get_ydata(), log["eta_cmd"][:, 0])
    assert lines[3].get_linestyle() == ":"
    f8 = figure(log, "fig8_velocities")
    solid_dashed = [ln for ln in _lines(f8) if ln.get_linestyle() != ":"]
    assert len(solid_dashed) == 2  # omega and v_x only: the unicycle has no v_y
    np.testing.assert_array_equal(solid_dashed[1].get_ydata(), log["eta"][:, 1])


def test_fig5_and_fig6(log):
    f5 = figure(log, "fig5_aux")
    lines = _lines(f5)
    for i in range(3):
        np.testing.assert_array_equal(lines[i].get_ydata(), log["z"][:, i])
        assert lines[i].get_linestyle() == STYLES[i]
    f6 = figure(log, "fig6_icr_zs")
    lines = _lines(f6)
    # p_Ix where the metrics judge it, a gap (NaN) where |omega| < ICR_OMEGA_MIN or p_Ix is NaN
    turning = np.abs(log["eta"][:, 0]) >= ICR_OMEGA_MIN
    assert not turning.all()
    np.testing.assert_array_equal(lines[0].get_ydata(), np.where(turning, log["p_ix"], np.nan))
    assert lines[0].get_linestyle() == "-" and lines[1].get_linestyle() == "--"
    np.testing.assert_array_equal(lines[1].get_ydata(), log["z_s"])
    bounds = sorted(float(ln.get_ydata()[0]) for ln in lines[2:])
    assert bounds == [log.meta["icr_low"], log.meta["icr_high"]]


def test_paper_figures_written_not_blank_and_chosen_by_plant(tmp_path, log):
    paths = paper_figures(log, tmp_path / "figures")
    names = [p.stem for p in paths]
    assert names == [
        "fig3_errors",
        "fig4_velocities",
        "fig5_aux",
        "fig6_icr_zs",
        "torques_and_wheels",
    ]
    for p in paths:
        assert p.is_file()
        _assert_not_blank(p)
    uni = RunLog(dict(log.signals), {**log.meta, "plant": "unicycle"})
    upaths = paper_figures(uni, tmp_path / "uni")
    assert [p.stem for p in upaths] == ["fig7_errors", "fig8_velocities"]
    for p in upaths:
        _assert_not_blank(p)
    assert figure_names(log, "all") == list(CAPTIONS)


def test_velocity_plant_without_torques_has_no_torque_figure(log):
    sig = dict(log.signals)
    n = log.n
    sig["torque"] = np.full((n, 2), np.nan)
    sig["wheel_normal"] = np.full((n, 4), np.nan)
    lg = RunLog(sig, {**log.meta, "plant": "ideal"})
    assert "torques_and_wheels" not in figure_names(lg)


def test_figures_are_reproducible(tmp_path, log):
    uni = RunLog(dict(log.signals), {**log.meta, "plant": "unicycle"})
    a = paper_figures(uni, tmp_path / "a")
    b = paper_figures(uni, tmp_path / "b")
    for pa, pb in zip(a, b, strict=True):
        assert pa.read_bytes() == pb.read_bytes()


def test_compare_plants_overlays_each_run(tmp_path, log):
    other = circle_log(duration=3.0, dt=0.02, radius=1.5, with_bodies=False)
    other.meta["plant"] = "ideal"
    out = compare_plants([log, other], tmp_path)
    assert out.name == "compare_plants.png"
    _assert_not_blank(out)
    # every run is drawn in every panel with its own data, in its own style
    fig = compare_figure([log, other])
    assert len(fig.axes) == len(COMPARE_PANELS) == 9
    for ax, (key, col, _) in zip(fig.axes, COMPARE_PANELS, strict=True):
        lines = _lines(fig, fig.axes.index(ax))
        assert [ln.get_label() for ln in lines] == ["synthetic", "ideal"]
        assert lines[0].get_linestyle() != lines[1].get_linestyle()
        for ln, lg in zip(lines, (log, other), strict=True):
            want = lg[key] if col is None else lg[key][:, col]
            np.testing.assert_array_equal(ln.get_ydata(), want)


def test_bad_input(tmp_path, log):
    with pytest.raises(InputError, match="unknown figure 'fig9'"):
        figure(log, "fig9")
    with pytest.raises(InputError, match="which"):
        figure_names(log, "some")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="no run logs"):
        compare_plants([], tmp_path)
    other = RunLog(dict(log.signals), {**log.meta, "scenario": "figure-eight"})
    with pytest.raises(InputError, match="different scenarios"):
        compare_plants([log, other], tmp_path)
    sig = {k: v for k, v in log.signals.items() if k != "z"}
    with pytest.raises(InputError, match="no signal 'z'"):
        paper_figures(RunLog(sig, log.meta), tmp_path)
    one = RunLog({k: v[:1] for k, v in log.signals.items()}, log.meta)
    with pytest.raises(InputError, match="at least 2"):
        paper_figures(one, tmp_path)
