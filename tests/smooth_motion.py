"""A motion for tests of the excitation's criterion and predictions."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from legid.base_parameters import BaseParameters, structural_base_parameters
from legid.excitation.plan import hang
from legid.model import RobotModel
from legid.regressors import BaseMotion, LimbRegressor


def smooth_motion() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(t, q, q̇, q̈) of 6 s of paper16 LF at 1 kHz, every joint moving one way (no reversal:
    the Coulomb columns stay smooth) at varied speed; t (N,) [s], the others (N, 4)."""
    t = np.arange(6000) / 1000.0
    v = np.array([0.3, -0.35, 0.4, -0.3])
    w = np.array([2.5, 3.1, 1.7, 2.2])
    q = v * t[:, None] + 0.04 * np.sin(w * t[:, None] + np.arange(4)) \
        + 0.015 * np.sin(2.7 * w * t[:, None]) + np.array([-0.9, 0.9, -0.3, 0.0])
    dq = v + 0.04 * w * np.cos(w * t[:, None] + np.arange(4)) \
        + 0.015 * 2.7 * w * np.cos(2.7 * w * t[:, None])
    ddq = -0.04 * w**2 * np.sin(w * t[:, None] + np.arange(4)) \
        - 0.015 * (2.7 * w) ** 2 * np.sin(2.7 * w * t[:, None])
    return t, q, dq, ddq


@dataclass(frozen=True)
class HangCase:
    """:func:`smooth_motion` on paper16's LF with the body hung: the limb's regressor and base
    parameters, the URDF's base-parameter values θ (n_b,), the body's motion, and the samples
    kept (N,) — the filter's first and last 500 left out, as the analysis trims them."""

    regressor: LimbRegressor
    base: BaseParameters
    theta: np.ndarray
    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    motion: BaseMotion
    kept: np.ndarray


def hang_case(model: RobotModel) -> HangCase:
    """The :class:`HangCase` of ``model`` (paper16)."""
    t, q, dq, ddq = smooth_motion()
    regressor = LimbRegressor(model, "LF")
    base = structural_base_parameters(regressor, moving_base=False)
    standard = model.standard_parameters()
    theta = base.values(np.array([standard.get(p, 0.0) for p in regressor.parameter_names]))
    kept = np.zeros(t.size, dtype=bool)
    kept[500:-500] = True
    return HangCase(regressor, base, theta, t, q, dq, ddq, hang(model)(t), kept)
