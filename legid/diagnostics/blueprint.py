"""The default layout of the ``.rrd``: what matters first, one tab per limb.

- **Overview**: the animated robot, the Markdown summary, every joint's held-out torque RMS.
- **<limb>** (one tab each, with three sub-tabs):
  *fits*: per joint, measured vs predicted torque of every method (left) and the residuals
  (right), the paper's Figs. 3–4; *signals*: raw (grey) and filtered q, q̇, q̈ of the limb's
  joints;
  *parameters*: the base-parameter table (truth, estimates ± σ of every method, then every
  solve's condition number).
- **IMU & contacts**: gyro, angular acceleration, specific force, true contact forces.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import rerun as rr
import rerun.blueprint as rrb

from legid.analysis import Setup
from legid.diagnostics import paths
from legid.diagnostics.robot import RobotView
from legid.model import Limb

#: Legends sit outside the curves' usual place (the top left: a fit starts at rest) and are
#: shown once per tab column (the residual plots share the torque plots' series). Shown is the
#: viewer's default: only the corner is stored (each setting is a column in the file).
_LEGEND = rrb.PlotLegend(corner=rrb.Corner2D.LeftTop)
_NO_LEGEND = rrb.PlotLegend(visible=False)


def robot_view(robot: RobotView) -> rrb.Spatial3DView:
    """The animated robot, seen from a camera that frames all of it."""
    return rrb.Spatial3DView(
        origin=paths.ROBOT, name="robot (recorded motion)",
        eye_controls=rrb.EyeControls3D(position=robot.eye, look_target=robot.target,
                                       eye_up=(0.0, 0.0, 1.0)),
    )


def default_blueprint(setup: Setup, *, robot: RobotView | None,
                      series: Mapping[str, Sequence[str]]) -> rrb.Blueprint:
    """The blueprint saved in the ``.rrd`` (the viewer opens on it); ``series``: limb name ->
    its predictions (methods, then ``truth``), the columns of its :func:`paths.torques`
    entities (:func:`paths.fit_series`)."""
    limbs = setup.limbs
    tabs: list[rrb.Container | rrb.View] = [_overview(limbs, robot=robot)]
    tabs += [_limb_tab(limb, series.get(limb.name, ())) for limb in limbs]
    tabs.append(_imu_tab(setup))
    return rrb.Blueprint(
        rrb.Tabs(*tabs, name="legid"),
        rrb.TimePanel(timeline="time"),
        collapse_panels=False,
    )


def _overview(limbs: Sequence[Limb], *, robot: RobotView | None) -> rrb.Container:
    left: list[rrb.Container | rrb.View] = []
    if robot is not None:
        left.append(robot_view(robot))
    joints = [j for limb in limbs for j in limb.joints]
    left.append(rrb.BarChartView(
        origin=paths.VALIDATION,
        name="held-out RMS [N·m]: " + ", ".join(f"{k} {j}" for k, j in enumerate(joints))))
    return rrb.Horizontal(
        rrb.Vertical(*left, row_shares=[2, 1] if robot is not None else None),
        rrb.TextDocumentView(origin=paths.SUMMARY, name="summary"),  # equal widths: default
        name="Overview",
    )


def _part(series: Sequence[str], part: str) -> list[rr.SeriesLines]:
    """A view's defaults for a :func:`paths.torques` entity (which sets neither): the names
    of the series of ``part`` and which series it draws. The hidden series are unnamed: the
    legend groups them in one empty entry instead of listing each."""
    names = paths.fit_names(series, part)
    return [rr.SeriesLines.from_fields(names=names, visible_series=[bool(n) for n in names])]


def _limb_tab(limb: Limb, series: Sequence[str]) -> rrb.Container:
    name, joints = limb.name, limb.joints
    torque, residual = _part(series, "torque"), _part(series, "residual")
    views: list[rrb.Container | rrb.View] = []
    for k, j in enumerate(joints):  # row k: joint k's torque, then its residual (one entity)
        views.append(rrb.TimeSeriesView(origin=paths.torques(name, j), name=f"{j} torque [N·m]",
                                        defaults=torque,
                                        plot_legend=_LEGEND if k == 0 else _NO_LEGEND))
        views.append(rrb.TimeSeriesView(origin=paths.torques(name, j),
                                        name=f"{j} residual [N·m] (measured − predicted)",
                                        defaults=residual, plot_legend=_NO_LEGEND))
    fits = rrb.Grid(*views, grid_columns=2, name="fits")
    units = {"q": "[rad]", "dq": "[rad/s]", "ddq": "[rad/s²]"}
    signals = rrb.Vertical(*[
        rrb.TimeSeriesView(origin=paths.joint_signals(name, qty),
                           name=f"{name} {qty} {units[qty]} (raw: faded grey)",
                           plot_legend=_LEGEND if qty == "q" else _NO_LEGEND)
        for qty in paths.QUANTITIES
    ], name="signals")
    parameters = rrb.TextDocumentView(origin=paths.parameter_table(name),
                                      name="base parameters")
    return rrb.Tabs(fits, signals, parameters, name=name)


def _imu_tab(setup: Setup) -> rrb.Container:
    views: list[rrb.Container | rrb.View] = []
    if setup.log.has_imu:
        views += [
            rrb.TimeSeriesView(origin=f"{paths.IMU}/angular_velocity", name="gyro ω [rad/s]"),
            rrb.TimeSeriesView(origin=f"{paths.IMU}/angular_acceleration",
                               name="angular acceleration ω̇ [rad/s²]"),
            rrb.TimeSeriesView(origin=f"{paths.IMU}/specific_force",
                               name="specific force f [m/s²]"),
        ]
    views += [rrb.TimeSeriesView(origin=f"contacts/{foot}", name=f"{foot} contact force [N]")
              for foot in setup.log.contacts]
    if not views:
        views.append(rrb.TextDocumentView(origin=paths.SUMMARY, name="no IMU, no contacts"))
    return rrb.Vertical(*views, name="IMU & contacts")
