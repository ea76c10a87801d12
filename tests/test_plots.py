"""Figures: the captions' signals and line styles plotted from the log's data, files written and not
blank, the unicycle/SSMR choice, the comparison overlay, bad input; and for every figure: every
axes has data and a y-label with a unit, nothing is clipped, and no legend covers a line."""

from __future__ import annotations

import re

import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.image import imread
from synthetic import circle_log

from ssmr_mj.errors import InputError
from ssmr_mj.metrics import ICR_OMEGA_MIN
from ssmr_mj.plots import (
    CAPTIONS,
    COMPARE_PANELS,
    STYLES,
    WHEEL_PANELS,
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
    # the bounds: rear axle -b and front axle a, each in its own style
    rear, front = lines[2:]
    assert [float(rear.get_ydata()[0]), float(front.get_ydata()[0])] == [
        log.meta["icr_low"],
        log.meta["icr_high"],
    ]
    assert "rear" in rear.get_label() and "front" in front.get_label()
    styles = {ln.get_linestyle() for ln in lines}
    assert len(styles) == len(lines) == 4  # p_Ix, z_s, -b, a: four different styles


def test_paper_figures_written_not_blank_and_chosen_by_plant(tmp_path, log):
    paths = paper_figures(log, tmp_path / "figures")
    names = [p.stem for p in paths]
    assert names == [
        "fig3_errors",
        "fig4_velocities",
        "fig5_aux",
        "fig6_icr_zs",
        "torques_and_wheels",
        "friction_limit",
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


def test_torque_panel_left_out_on_a_velocity_plant(log):
    """The paper's plants have no torques: torques_and_wheels draws only the panels with data."""
    sig = dict(log.signals)
    sig["torque"] = np.full((log.n, 2), np.nan)
    lg = RunLog(sig, {**log.meta, "plant": "ideal"})
    assert "torques_and_wheels" in figure_names(lg)  # wheel speeds, N_i, mu_i, s remain
    fig = figure(lg, "torques_and_wheels")
    assert len(fig.axes) == len(WHEEL_PANELS) - 1
    assert not any("torque" in ax.get_ylabel() for ax in fig.axes)
    assert "Torques" not in fig.axes[0].get_title()
    full = figure(log, "torques_and_wheels")
    assert len(full.axes) == len(WHEEL_PANELS) and "torque" in full.axes[0].get_ylabel()
    # the wheel speeds are plotted, each wheel from its own column
    ax = next(a for a in full.axes if "wheel speed" in a.get_ylabel())
    for i, ln in enumerate(ax.get_lines()):
        np.testing.assert_array_equal(ln.get_ydata(), log["wheel_speed"][:, i])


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
            if key == "p_ix":  # masked as in fig. 6: where the metrics judge it
                want = np.where(np.abs(lg["eta"][:, 0]) >= ICR_OMEGA_MIN, want, np.nan)
            np.testing.assert_array_equal(ln.get_ydata(), want)
    # the p_Ix panel really is masked somewhere in this log (fixture: omega = 0.05 there)
    p_ix_line = _lines(fig, [k for k, _, _ in COMPARE_PANELS].index("p_ix"))[0]
    assert np.isnan(p_ix_line.get_ydata()[20:30]).all()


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


# ------------------------------------------------------------------ every figure's readability

_UNIT = re.compile(r"\[[^\]]+\]")


def _figure_problems(fig: Figure) -> list[str]:
    """What makes a figure mislead: an axes without data, a y-label without a unit, a label or
    legend clipped by the canvas, a legend over any line's data (display coordinates)."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    canvas = fig.bbox
    problems = []
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None] + fig.legends
    for k, ax in enumerate(fig.axes):
        data = [
            ln for ln in ax.get_lines()
            if len(ln.get_xdata()) > 2 and np.isfinite(np.asarray(ln.get_ydata(), float)).any()
        ]  # fmt: skip
        if not data:
            problems.append(f"axes {k}: no data")
        label = ax.yaxis.get_label()
        if not _UNIT.search(label.get_text()):
            problems.append(f"axes {k}: y-label {label.get_text()!r} has no [unit]")
        box = label.get_window_extent(renderer)
        if box.x0 < canvas.x0 or box.y0 < canvas.y0 or box.y1 > canvas.y1:
            problems.append(f"axes {k}: y-label clipped")
        for ln in ax.get_lines():
            xy = np.column_stack([ln.get_xdata(), ln.get_ydata()]).astype(float)
            pts = ax.transData.transform(xy[np.all(np.isfinite(xy), axis=1)])
            for j, leg in enumerate(legends):
                lb = leg.get_window_extent(renderer)
                inside = (
                    (pts[:, 0] >= lb.x0) & (pts[:, 0] <= lb.x1)
                    & (pts[:, 1] >= lb.y0) & (pts[:, 1] <= lb.y1)
                )  # fmt: skip
                if inside.any():
                    problems.append(f"axes {k}: legend {j} covers {ln.get_label()!r}")
    for j, leg in enumerate(legends):
        lb = leg.get_window_extent(renderer)
        if lb.x0 < canvas.x0 or lb.x1 > canvas.x1 or lb.y0 < canvas.y0 or lb.y1 > canvas.y1:
            problems.append(f"legend {j} clipped by the canvas")
    return problems


@pytest.mark.parametrize("name", list(CAPTIONS))
def test_every_figure_has_data_units_and_no_legend_over_lines(log, name):
    assert _figure_problems(figure(log, name)) == []


def test_every_figure_of_a_velocity_plant_and_the_overlay_are_readable(log):
    sig = dict(log.signals)
    sig["torque"] = np.full((log.n, 2), np.nan)
    ideal = RunLog(sig, {**log.meta, "plant": "ideal"})
    for name in figure_names(ideal):
        assert _figure_problems(figure(ideal, name)) == [], name
    assert _figure_problems(compare_figure([log, ideal])) == []


def test_the_readability_check_catches_a_legend_on_the_data(log):
    """The check above can fail: a legend placed on the lines, a bare y-label, an empty axes."""
    fig = figure(log, "fig3_errors")
    ax = fig.axes[0]
    ax.legend(loc="center")  # over the data
    ax.set_ylabel("errors")
    fig.add_subplot(2, 2, 4).set_ylabel("empty [m]")
    problems = _figure_problems(fig)
    assert any("legend 0 covers" in p for p in problems), problems
    assert any("has no [unit]" in p for p in problems)
    assert any("no data" in p for p in problems)
