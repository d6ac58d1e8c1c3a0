"""The recorder's own excitations as sampled motions, to compare a design with.

``legid-record``'s hang with the ``ideal`` profile gives the exact motion of its Table II
torques, its multisine (paper16) or its random Fourier trajectory (other robots); the
recorder (PyBullet) is imported only when a reference is asked for.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from legid.excitation.plan import Trajectory

#: name -> the recorder's ``excitation`` (paper16: Table II and multisine; others: fourier).
PAPER16_REFERENCES = {"Table II": "table2", "multisine": "multisine"}
URDF_REFERENCES = {"recorder fourier": "fourier"}


def references_for(urdf: Path | None) -> dict[str, str]:
    """The recorder excitations to compare with for this robot (None: paper16)."""
    return dict(PAPER16_REFERENCES if urdf is None else URDF_REFERENCES)


def recorder_motion(kind: str, *, urdf: Path | None, duration_s: float, seed: int,
                    rate_hz: float) -> Trajectory:
    """The exact joint motion of ``legid-record --scenario hang --excitation KIND``."""
    from recorder.scenarios import ScenarioConfig, simulate

    result = simulate(ScenarioConfig(
        scenario="hang", profile="ideal", seed=seed, duration_s=duration_s,
        joint_rate_hz=rate_hz, imu_rate_hz=rate_hz, excitation=kind, urdf=urdf))
    t = result.joints.t_ns.astype(np.float64) * 1e-9
    return Trajectory(t, tuple(result.joints.names), result.q, result.dq, result.ddq)
