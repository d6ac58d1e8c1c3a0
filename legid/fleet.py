"""A fleet of robots over time: one identification per log and one pooled per robot, and the
base parameters that changed from one log of a robot to its next (``legid-fleet``).

``DIR/<robot>/*.mcap``: every log is surveyed (pass 1), each robot's base parameters are found
once from all its logs (so that every log of a robot estimates the same combinations), every
log's rows are accumulated (pass 2), and from those accumulators come each log's own estimates
and the robot's pooled ones. Both passes are maps over all the logs of all the robots through
one :class:`~legid.parallel.Runner`. A parameter *changed* when its estimate moved from the
robot's previous log (by start time) by more than ``threshold`` combined standard errors,
``|new − previous| / √(σ_prev² + σ_new²)``.
"""

from __future__ import annotations

import datetime
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from legid.analysis import LimbAnalysis
from legid.errors import OptionError
from legid.log_paths import is_log
from legid.log_survey import SurveyedLog
from legid.options import AnalysisOptions
from legid.parallel import Runner, SerialRunner
from legid.pooled import (
    PooledAnalysis,
    alone,
    check_same_robot,
    pool,
    pooled_bases,
    rows_of,
    same_friction,
    survey_logs,
)

#: Default change threshold [combined standard errors].
DEFAULT_THRESHOLD = 4.0
#: The ``log`` of a robot's pooled rows in the summary.
POOLED = "pooled"


@dataclass(frozen=True)
class Estimate:
    """One base parameter of one limb by one method, from one log (or pooled)."""

    robot: str
    log: str
    time: str
    limb: str
    parameter: str
    estimate: float
    std_error: float
    method: str


@dataclass(frozen=True)
class Change:
    """A base parameter that moved from a robot's previous log to this one."""

    robot: str
    log: str
    limb: str
    parameter: str
    previous: float
    new: float
    change_sigma: float
    method: str


@dataclass(frozen=True)
class RobotHistory:
    """One robot: its logs (by start time), each log's own limbs, and the pooled analysis."""

    robot: str
    logs: tuple[str, ...]
    times: tuple[str, ...]
    per_log: tuple[dict[str, LimbAnalysis], ...]
    pooled: PooledAnalysis


@dataclass(frozen=True)
class FleetResult:
    """What :func:`analyze_fleet` found."""

    robots: tuple[RobotHistory, ...]
    estimates: tuple[Estimate, ...]
    changes: tuple[Change, ...]
    threshold: float


def fleet_logs(folder: str | os.PathLike[str]) -> dict[str, list[str]]:
    """robot -> its logs: ``folder/<robot>/`` and the logs directly inside (name order).

    Raises:
        OptionError: ``folder`` is not a folder, or holds no robot folder with logs.
    """
    root = Path(folder)
    if not root.is_dir():
        raise OptionError(f"{folder}: not a folder: give a folder with one folder of logs per "
                          "robot (DIR/<robot>/*.mcap)", option="fleet", value=str(folder))
    robots = {}
    for sub in sorted(root.iterdir()):
        if sub.is_dir() and not is_log(sub):
            logs = [str(p) for p in sorted(sub.iterdir()) if is_log(p)]
            if logs:
                robots[sub.name] = logs
    if not robots:
        raise OptionError(f"{folder} holds no robot folder with logs: expected "
                          f"{folder}/<robot>/*.mcap", option="fleet", value=str(folder))
    return robots


def _start(log: SurveyedLog) -> tuple[int, str]:
    return log.survey.first_ns, log.setup.source


def _iso(ns: int) -> str:
    stamp = datetime.datetime.fromtimestamp(ns / 1e9, tz=datetime.UTC)
    return stamp.isoformat(timespec="milliseconds").replace("+00:00", "Z")


def analyze_fleet(folder: str | os.PathLike[str], options: AnalysisOptions, *,
                  threshold: float = DEFAULT_THRESHOLD, runner: Runner | None = None
                  ) -> FleetResult:
    """Identify every log of every robot of ``folder`` and pool each robot's logs.

    Raises:
        OptionError: no robot folder, a bad ``threshold``; LegidError: a log fails, or a
            robot's logs are not of one robot.
    """
    if not (threshold > 0 and np.isfinite(threshold)):
        raise OptionError(f"`threshold` must be a positive number of standard errors, got "
                          f"{threshold}", option="threshold", value=threshold)
    options.validate()
    runner = runner or SerialRunner()
    robots = fleet_logs(folder)
    paths = [p for logs in robots.values() for p in logs]
    surveyed = dict(zip(paths, survey_logs(paths, options, runner), strict=True))
    ordered: dict[str, list[SurveyedLog]] = {}
    bases = {}
    for robot, robot_paths in robots.items():
        ordered[robot] = sorted((surveyed[p] for p in robot_paths), key=_start)
        check_same_robot(ordered[robot])
        ordered[robot] = same_friction(ordered[robot])
        bases[robot] = pooled_bases(ordered[robot]) if options.methods else {}
    flat = [(robot, log) for robot, robot_logs in ordered.items() for log in robot_logs]
    rows = rows_of([log for _, log in flat], [bases[robot] for robot, _ in flat], runner)
    histories: list[RobotHistory] = []
    estimates: list[Estimate] = []
    changes: list[Change] = []
    k = 0
    for robot, logs in ordered.items():
        robot_rows = rows[k : k + len(logs)]
        k += len(logs)
        per_log = tuple({ident.limb.name: alone(ident) for ident in idents}
                        for idents in robot_rows)
        names = tuple(Path(log.setup.source).name for log in logs)
        times = tuple(_iso(log.survey.first_ns) for log in logs)
        pooled = pool(logs, robot_rows)
        history = RobotHistory(robot, names, times, per_log, pooled)
        histories.append(history)
        for name, time, limbs in zip(names, times, per_log, strict=True):
            estimates.extend(_estimates(robot, name, time, limbs))
        estimates.extend(_estimates(robot, POOLED, "", pooled.analysis.limbs))
        changes.extend(_changes(history, threshold))
    return FleetResult(tuple(histories), tuple(estimates), tuple(changes), threshold)


def _estimates(robot: str, log: str, time: str, limbs: Mapping[str, LimbAnalysis]
               ) -> list[Estimate]:
    out: list[Estimate] = []
    for limb_name, limb in limbs.items():
        expressions = limb.base.expressions()
        for method, outcome in limb.methods.items():
            result = outcome.result
            out.extend(Estimate(robot, log, time, limb_name, expressions[i],
                                float(result.estimates[i]), float(result.std_errors[i]), method)
                       for i in range(len(expressions)))
    return out


def _changes(history: RobotHistory, threshold: float) -> list[Change]:
    out: list[Change] = []
    for k in range(1, len(history.logs)):
        before, now = history.per_log[k - 1], history.per_log[k]
        for limb_name, limb in now.items():
            expressions = limb.base.expressions()
            for method, outcome in limb.methods.items():
                new = outcome.result
                old = before[limb_name].methods[method].result
                sigma = np.hypot(old.std_errors, new.std_errors)
                z = (new.estimates - old.estimates) / np.where(sigma > 0, sigma, np.inf)
                out.extend(
                    Change(history.robot, history.logs[k], limb_name, expressions[i],
                           float(old.estimates[i]), float(new.estimates[i]), float(z[i]), method)
                    for i in np.flatnonzero(np.abs(z) > threshold))
    return out


def changed_parameters(result: FleetResult, robot: str) -> list[tuple[str, str, str]]:
    """(limb, parameter, method) of every change of ``robot``, each once, in order."""
    return list(dict.fromkeys((c.limb, c.parameter, c.method) for c in result.changes
                              if c.robot == robot))


def estimates_of(result: FleetResult, robot: str, limb: str, parameter: str, method: str
                 ) -> tuple[list[str], list[float], list[float]]:
    """A parameter's per-log history: log names, estimates, standard errors."""
    rows = [e for e in result.estimates if (e.robot, e.limb, e.parameter, e.method)
            == (robot, limb, parameter, method) and e.log != POOLED]
    return [e.log for e in rows], [e.estimate for e in rows], [e.std_error for e in rows]


def columns(rows: Sequence[Estimate] | Sequence[Change]) -> list[str]:
    """The CSV header of estimates or changes."""
    if rows and isinstance(rows[0], Change):
        return ["robot", "log", "limb", "parameter", "previous", "new", "change_sigma", "method"]
    return ["robot", "log", "time", "limb", "parameter", "estimate", "std_error", "method"]


__all__ = ["DEFAULT_THRESHOLD", "POOLED", "Change", "Estimate", "FleetResult", "RobotHistory",
           "analyze_fleet", "changed_parameters", "columns", "estimates_of", "fleet_logs"]
