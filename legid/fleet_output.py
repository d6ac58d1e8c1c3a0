"""``legid-fleet``'s folder: ``summary.csv``, ``changes.csv`` and a plot per robot of the
parameters that changed (matplotlib, the ``report`` extra; skipped with a note without it)."""

from __future__ import annotations

import csv
import dataclasses
import os
from pathlib import Path

from legid.fleet import FleetResult, changed_parameters, columns, estimates_of
from legid.outputs import AtomicFolder

#: The file that marks a folder as legid-fleet's (``force`` replaces only such a folder).
MARKER = "summary.csv"
#: At most this many changed parameters are drawn per robot (the largest changes).
MAX_PLOTTED = 24


def write_fleet(result: FleetResult, folder: str | os.PathLike[str], *, force: bool
                ) -> list[str]:
    """Write the fleet's folder atomically; returns one line per file written (and notes)."""
    lines: list[str] = []
    with AtomicFolder(folder, force=force, marker=MARKER) as out:
        _csv(out.temp / "summary.csv", columns(result.estimates) if result.estimates else
             columns([]), [dataclasses.astuple(e) for e in result.estimates])
        change_columns = ["robot", "log", "limb", "parameter", "previous", "new",
                          "change_sigma", "method"]
        _csv(out.temp / "changes.csv", change_columns,
             [dataclasses.astuple(c) for c in result.changes])
        lines.append(f"estimates: {Path(folder) / 'summary.csv'} ({len(result.estimates)} rows)")
        lines.append(f"changes: {Path(folder) / 'changes.csv'} ({len(result.changes)} above "
                     f"{result.threshold:g}σ)")
        try:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure
        except ImportError:
            lines.append("plots: not drawn (needs matplotlib: pip install 'legid[report]')")
            return lines
        for history in result.robots:
            changed = changed_parameters(result, history.robot)
            if not changed:
                continue
            biggest = {key: max(abs(c.change_sigma) for c in result.changes
                                if (c.robot, c.limb, c.parameter, c.method)
                                == (history.robot, *key)) for key in changed}
            changed = sorted(changed, key=lambda key: -biggest[key])[:MAX_PLOTTED]
            cols = min(4, len(changed))
            rows = -(-len(changed) // cols)
            figure = Figure(figsize=(3.2 * cols, 2.4 * rows), layout="constrained")
            FigureCanvasAgg(figure)
            for i, (limb, parameter, method) in enumerate(changed):
                ax = figure.add_subplot(rows, cols, i + 1)
                logs, values, errors = estimates_of(result, history.robot, limb, parameter,
                                                    method)
                ax.errorbar(range(len(logs)), values, yerr=[3 * e for e in errors], fmt="o-",
                            capsize=3)
                ax.set_xticks(range(len(logs)), [Path(n).stem for n in logs], fontsize=7)
                title = parameter if len(parameter) <= 40 else parameter[:39] + "…"
                ax.set_title(f"{limb} {title} ({method})", fontsize=8)
                ax.tick_params(labelsize=7)
            figure.suptitle(f"{history.robot}: parameters that changed by more than "
                            f"{result.threshold:g}σ (bars: ±3σ)", fontsize=9)
            name = f"{history.robot}_changes.png"
            figure.savefig(out.temp / name, dpi=90)
            lines.append(f"plot: {Path(folder) / name}")
    return lines


def _csv(path: Path, header: list[str], rows: list[tuple[object, ...]]) -> None:
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        writer.writerows(rows)


__all__ = ["MARKER", "write_fleet"]
