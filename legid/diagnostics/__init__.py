"""The ``.rrd`` of an analysis, for the Rerun viewer: the only package that imports rerun.

:func:`write_rrd` logs the robot animated with the recorded motion, raw and filtered joint
signals, measured vs predicted torques and residuals per method (Figs. 3–4), IMU signals, true
contact forces, base-parameter estimates beside the truth, condition numbers and a Markdown
summary, with a default blueprint. Entity paths: :mod:`legid.diagnostics.paths`; the views:
:mod:`legid.diagnostics.blueprint`; see ``docs/diagnostics.md``.
"""

from legid.diagnostics.writer import APPLICATION_ID, default_rrd_path, write_rrd

__all__ = ["APPLICATION_ID", "default_rrd_path", "write_rrd"]
