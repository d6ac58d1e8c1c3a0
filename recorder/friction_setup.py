"""The run's joint friction: the configured values or defaults scaled to the robot
(``recorder.joint_friction``), the sub-steps, the Coulomb model, and what an unstable run advises.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from recorder.blocks import JointFriction
from recorder.config import ScenarioConfig
from recorder.joint_friction import coulomb_kick, needs_stiction, scaled_friction, substeps
from recorder.sim import Simulation


def run_friction(
    config: ScenarioConfig, urdf_text: str, urdf_dir: Path | None, paths: Sequence[Path],
    dt: float,
) -> JointFriction:
    """The friction of the run: the configured values, or defaults scaled to the robot."""
    with Simulation(urdf_text, dt=dt, fixed_base=True, urdf_dir=urdf_dir,
                    mesh_paths=paths) as helper:
        j = len(helper.joint_names)
        mass_matrix = helper.mass_matrix(np.zeros(j)) if j else np.zeros((0, 0))
        moving = helper.moving_mass()
    if config.urdf is None:
        fv_default, fc_default = 1.0, 1.0  # the paper's values for paper16
    else:
        fv_default, fc_default = scaled_friction(np.diag(mass_matrix), moving)
    fv = fv_default if config.fv is None else config.fv
    fc = fc_default if config.fc is None else config.fc
    steps = config.substeps if config.substeps else substeps(mass_matrix, fv, dt)
    kick = coulomb_kick(mass_matrix, np.full(j, fc), dt / steps)
    stiction = (config.coulomb == "stiction"
                or (config.coulomb == "auto" and needs_stiction(kick)))
    return JointFriction(np.full(j, fv), np.full(j, fc), np.full(j, config.fo),
                         stiction=stiction, substeps=steps,
                         coulomb_kick=np.zeros(j) if stiction else kick)


def stability_advice(config: ScenarioConfig, f: JointFriction) -> str:
    fv = float(f.fv[0]) if len(f.fv) else 0.0
    fc = float(f.fc[0]) if len(f.fc) else 0.0
    advice = (f"lower --fv/--fc (now {fv:g} N·m·s/rad, {fc:g} N·m; leave them unset for "
              "defaults scaled to the robot)")
    if not f.stiction:
        advice += ", use --coulomb stiction"
    if config.substeps:
        advice += f", leave --substeps ({config.substeps}) automatic"
    return advice + " or raise --joint-rate"


__all__ = ["run_friction", "stability_advice"]
