"""Foot contact forces from identified limb dynamics, with no force sensor (paper §4, Fig. 5).

Each limb's decoupled equations (paper §2) hold on a walking robot too, with the ground's force
F on the foot as the only unmodelled term: ``H(q, q̇, q̈, ω, ω̇, f) δ = τ + Jᵀ F``, where J is the
translational Jacobian of the foot's contact point in the base frame. With the identified base
parameters, the joint-space residual ``r = H_b δ̂_b − τ`` is ``Jᵀ F``; a 3-joint leg gives F by
solving the 3×3 system, a 4-joint leg a least-squares F, ``F = (J Jᵀ)⁻¹ J r``. F is rotated into
the world with the IMU's orientation (``world_from_base = world_from_imu · base_from_imuᵀ``; the
identity when the IMU is not used), and low-pass filtered — zero-phase Butterworth, the same
filter on the simulator's ground truth — as the paper does before comparing.

Every sample is estimated (the analysis's moving-sample selection is for identification only);
each limb's equations (``LimbDynamics``) are evaluated in chunks, as for the torques of
:mod:`legid.predictions`.

Parameters come from the analysis itself (``analysis.limbs[limb].methods[method]``) or from
another log's ``legid-analyze --json`` file (``legid.parameter_files``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from scipy import signal as sps

from legid.analysis import Analysis, Conditioned
from legid.errors import IdentificationError
from legid.limb_dynamics import LimbDynamics
from legid.model import Limb
from legid.options import CHUNK_SAMPLES, MethodName
from legid.parameter_files import LimbParameters
from legid.recording import WrenchSamples
from legid.regressors import LimbRegressor
from legid.sample_selection import windows_of
from legid.schema import STANDARD_GRAVITY

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Low-pass cutoff of estimate and truth [Hz]: six times the trot's 1.7 Hz step frequency keeps
#: the load transfer between legs, and lies below the impact transients the 1 kHz contact solver
#: produces (which no joint-torque model reproduces sample by sample). docs/contact-forces.md
#: gives the error for other cutoffs.
DEFAULT_CUTOFF_HZ = 10.0
#: Order of the Butterworth low-pass (applied forwards and backwards: zero phase, order 4).
FILTER_ORDER = 2
#: A foot is in stance where its unfiltered true vertical force exceeds this share of its weight
#: share m g / n_feet: above the solver's contact noise, far below any supporting load.
STANCE_THRESHOLD_SHARE = 0.02
#: Samples this close to either end of the log are left out of the error figures [s]: the
#: zero-phase filter's edge transient lasts a few 1/cutoff, and a simulated log starts with the
#: feet landing (a 1 ms impact no low-pass can follow).
EDGE_S = 0.25
Phase = Literal["all", "stance", "swing"]


@dataclass(frozen=True)
class FootForces:
    """Estimated (and true) contact force of one foot on the analysis clock, world frame.

    Attributes:
        limb: the limb; foot: its foot link (the ``/contacts/<foot>`` name).
        t_s: (N,) [s]. estimated: (N, 3) low-pass filtered estimate [N].
        truth: (N, 3) the simulator's force, low-pass filtered the same way [N], or None.
        stance: (N,) True where the foot is on the ground (from the unfiltered truth; from the
            estimate when there is no truth).
        cutoff_hz: the low-pass cutoff [Hz].
        evaluated: (N,) the samples the error figures use (all but :data:`EDGE_S` at each end).
        weight_share: the robot's weight divided by its number of feet [N].
    """

    limb: str
    foot: str
    t_s: FloatArray
    estimated: FloatArray
    truth: FloatArray | None
    stance: BoolArray
    cutoff_hz: float
    evaluated: BoolArray
    weight_share: float = 0.0

    def errors(self, part: Phase = "all") -> dict[str, float | None]:
        """RMS errors [N] on ``"all"``, ``"stance"`` or ``"swing"`` samples: vertical, 3-D,
        and the RMS of the true vertical force (None without truth or samples)."""
        phase = {"all": np.ones_like(self.stance), "stance": self.stance,
                 "swing": ~self.stance}.get(part)
        if phase is None:
            raise ValueError(f"part must be 'all', 'stance' or 'swing', got {part!r}")
        rows = phase & self.evaluated
        if self.truth is None or not rows.any():
            return {"rms_error_vertical": None, "rms_error_3d": None, "truth_rms": None}
        error = self.estimated[rows] - self.truth[rows]
        return {
            "rms_error_vertical": float(np.sqrt(np.mean(error[:, 2] ** 2))),
            "rms_error_3d": float(np.sqrt(np.mean(np.sum(error**2, axis=1)))),
            "truth_rms": float(np.sqrt(np.mean(self.truth[rows, 2] ** 2))),
        }

    def summary(self) -> dict[str, Any]:
        """JSON-ready: the errors on all samples, plus ``stance`` and ``swing`` blocks."""
        out: dict[str, Any] = dict(self.errors("all"))
        out["stance"] = self.errors("stance")
        out["swing"] = self.errors("swing")
        out["stance_fraction"] = float(self.stance[self.evaluated].mean())
        out["cutoff_hz"] = self.cutoff_hz
        return out


def estimate_contact_forces(
    analysis: Analysis,
    parameters: Mapping[str, LimbParameters] | None = None,
    *,
    method: MethodName = "eb",
    cutoff_hz: float = DEFAULT_CUTOFF_HZ,
    chunk: int = CHUNK_SAMPLES,
) -> dict[str, FootForces]:
    """Contact force of every analysed limb's foot, from its decoupled dynamics.

    Args:
        analysis: what :func:`legid.pipeline.analyze` returned (its signals, model, options).
        parameters: limb -> base parameters from another log (:func:`load_parameters`); None
            uses the analysis's own ``method`` estimates.
        method: which method's estimates to use when ``parameters`` is None.
        cutoff_hz: low-pass cutoff of estimate and truth [Hz] (≤ 0: no filter).
        chunk: samples per regressor evaluation (memory bound).
    Returns:
        foot link name -> :class:`FootForces`, in the analysis's limb order.
    """
    inputs = analysis.whole("contact-force estimation")
    signals, model = inputs.signals, analysis.model
    n_total = signals.t_s.shape[0]
    use_imu = analysis.setup.motion.from_imu
    world_from_base = _world_from_base(analysis, inputs) if use_imu else np.broadcast_to(
        np.eye(3), (n_total, 3, 3))
    up_in_base = world_from_base[:, 2, :]  # row 2 of R = Rᵀ ẑ
    mass = _total_mass(analysis)
    t = signals.t_s
    evaluated = (t - t[0] >= EDGE_S) & (t[-1] - t >= EDGE_S)
    out: dict[str, FootForces] = {}
    for limb in _limbs(analysis):
        name = limb.name
        dynamics = _dynamics(analysis, limb, inputs)
        standard = _standard_parameters(analysis, name, dynamics, parameters, method)
        q, _, _, tau = dynamics.joint_signals(signals, slice(None))
        predicted = dynamics.predict_standard(signals, standard, chunk=chunk)
        regressor = dynamics.regressor
        sphere = model.foot_sphere(name)
        _, jac = regressor.foot_kinematics(
            q, sphere.center, offset_in_base=-sphere.radius * up_in_base
        )
        force_base = solve_foot_force(jac, predicted - tau)
        force = np.einsum("nij,nj->ni", world_from_base, force_base)
        foot = limb.foot
        truth_raw = _truth(inputs.recording.contacts.get(foot), signals.t_ns)
        share = mass * STANDARD_GRAVITY / max(len(analysis.model.limbs), 1)
        if truth_raw is not None:
            stance = truth_raw[:, 2] > STANCE_THRESHOLD_SHARE * share
        else:
            stance = np.asarray(lowpass(force, signals.rate_hz, cutoff_hz)[:, 2]
                                > 0.25 * share)
        out[foot] = FootForces(
            limb=name,
            foot=foot,
            t_s=signals.t_s,
            estimated=lowpass(force, signals.rate_hz, cutoff_hz),
            truth=None if truth_raw is None else lowpass(truth_raw, signals.rate_hz, cutoff_hz),
            stance=stance,
            cutoff_hz=cutoff_hz,
            evaluated=evaluated,
            weight_share=share,
        )
    return out


#: Swing: the estimated vertical force stays below this share of the foot's weight share.
SWING_THRESHOLD_SHARE = 0.02
#: Swing windows are shrunk by this much at both ends [s], so that samples the contact's onset
#: and release reach through the filters are left out.
SWING_MARGIN_S = 0.05
#: Shortest swing window kept [s].
SWING_MIN_S = 0.05


def swing_windows(
    forces: Mapping[str, FootForces],
    *,
    threshold_share: float = SWING_THRESHOLD_SHARE,
    margin_s: float = SWING_MARGIN_S,
    min_s: float = SWING_MIN_S,
) -> dict[str, tuple[tuple[float, float], ...]]:
    """Limb -> the contact-free time intervals [s] of its foot, from the *estimated* force.

    A sample is in swing when the estimated vertical force is below ``threshold_share`` of the
    foot's share of the robot's weight; runs of such samples are shrunk by ``margin_s`` at both
    ends (the low-pass filter smears the contact's onset and release) and kept when at least
    ``min_s`` long. No force sensor is used: the estimate comes from the limb's dynamics
    identified on another log. Pass the result as ``AnalysisOptions.sample_windows``.
    """
    out: dict[str, tuple[tuple[float, float], ...]] = {}
    for forces_of_foot in forces.values():
        f = forces_of_foot
        swing = (f.estimated[:, 2] < threshold_share * f.weight_share) & f.evaluated
        out[f.limb] = windows_of(f.t_s, swing, shrink_s=margin_s, min_s=min_s)
    return out


def _limbs(analysis: Analysis) -> list[Limb]:
    """The analysed limbs; without identification (``methods=()``), the selected ones."""
    if analysis.limbs:
        return [limb.limb for limb in analysis.limbs.values()]
    wanted = analysis.options.limbs
    return [limb for limb in analysis.model.limbs if wanted is None or limb.name in wanted]


def solve_foot_force(jacobian: FloatArray, residual: FloatArray) -> FloatArray:
    """(N, 3) force F with ``Jᵀ F = r`` in the least-squares sense, per sample.

    Args:
        jacobian: (N, 3, n) contact-point Jacobians [m/rad]; n ≥ 3.
        residual: (N, n) joint-space residual ``H δ − τ`` [N·m].
    """
    jjt = np.einsum("nij,nkj->nik", jacobian, jacobian)
    rhs = np.einsum("nij,nj->ni", jacobian, residual)
    try:
        return np.asarray(np.linalg.solve(jjt, rhs[..., None])[..., 0])
    except np.linalg.LinAlgError as err:
        raise IdentificationError(
            "a foot Jacobian is singular (a straight leg?): the contact force is not determined "
            "at every sample; check the limb definitions and foot link"
        ) from err


def lowpass(x: FloatArray, rate_hz: float, cutoff_hz: float) -> FloatArray:
    """Zero-phase Butterworth low-pass of (N, ...) samples along time (a copy if cutoff ≤ 0)."""
    if cutoff_hz <= 0:
        return np.array(x, dtype=np.float64)
    nyquist = 0.5 * rate_hz
    if cutoff_hz >= nyquist:
        raise IdentificationError(
            f"contact-force cutoff {cutoff_hz} Hz is not below the Nyquist frequency "
            f"{nyquist} Hz; pass a lower cutoff"
        )
    sos = sps.butter(FILTER_ORDER, cutoff_hz / nyquist, output="sos")
    return np.asarray(sps.sosfiltfilt(sos, x, axis=0))


def _dynamics(analysis: Analysis, limb: Limb, inputs: Conditioned) -> LimbDynamics:
    """The limb's equations: the analysis's own, or built with its options (no identification
    ran)."""
    if limb.name in analysis.limbs:
        return analysis.limbs[limb.name].dynamics
    options = analysis.options
    # With the offset left to the data, the parameters loaded may have fo or not: the model
    # with it takes both (an absent fo is 0).
    friction = options.friction
    friction = friction.with_offset() if friction.choose_offset else friction
    regressor = LimbRegressor(analysis.model, limb.name, friction=friction,
                              rotation=options.rotation)
    return LimbDynamics(regressor, analysis.setup.motion, inputs.signals.joint_names)


def _standard_parameters(
    analysis: Analysis,
    limb: str,
    dynamics: LimbDynamics,
    parameters: Mapping[str, LimbParameters] | None,
    method: MethodName,
) -> FloatArray:
    if parameters is not None:
        if limb not in parameters:
            raise IdentificationError(
                f"the loaded parameters have no limb {limb} (they have "
                f"{', '.join(parameters)}); load a file of the same robot"
            )
        return parameters[limb].standard_vector(dynamics.regressor.parameter_names)
    if limb not in analysis.limbs:
        raise IdentificationError(
            f"limb {limb} was not identified in this analysis: give parameters identified on "
            "another log (`params`)"
        )
    outcome = analysis.limbs[limb].methods.get(method)
    if outcome is None:
        raise IdentificationError(
            f"limb {limb}: the analysis ran no method {method!r} (it ran "
            f"{', '.join(analysis.limbs[limb].methods)}); pick one of those"
        )
    base = analysis.limbs[limb].base
    vector = np.zeros(dynamics.regressor.n_parameters)
    vector[base.independent] = outcome.result.fitted_parameters
    return vector


def _world_from_base(analysis: Analysis, inputs: Conditioned) -> FloatArray:
    """(N, 3, 3) world_from_base on the analysis clock, from the IMU's orientation."""
    imu = inputs.recording.imu
    stamps = inputs.signals.t_ns
    n = stamps.shape[0]
    if imu is None or imu.orientation_xyzw is None:
        return np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    index = np.clip(np.searchsorted(imu.t_ns, stamps), 0, imu.t_ns.size - 1)
    previous = np.clip(index - 1, 0, imu.t_ns.size - 1)
    closer = np.abs(imu.t_ns[previous] - stamps) < np.abs(imu.t_ns[index] - stamps)
    index = np.where(closer, previous, index)
    world_from_imu = _quat_to_matrix(imu.orientation_xyzw[index])
    return np.asarray(world_from_imu @ analysis.model.imu_rotation_in_base.T)


def _quat_to_matrix(xyzw: FloatArray) -> FloatArray:
    q = xyzw / np.linalg.norm(xyzw, axis=-1, keepdims=True)
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], axis=-2)


def _truth(wrench: WrenchSamples | None, t_ns: NDArray[np.int64]) -> FloatArray | None:
    """(N, 3) the true force [N] at the analysis stamps (linear interpolation), or None."""
    if wrench is None or wrench.t_ns.size == 0:
        return None
    t = (t_ns - wrench.t_ns[0]).astype(np.float64)
    source = (wrench.t_ns - wrench.t_ns[0]).astype(np.float64)
    return np.stack([np.interp(t, source, wrench.force[:, i]) for i in range(3)], axis=1)


def _total_mass(analysis: Analysis) -> float:
    """Mass of the robot [kg] from its URDF model (the base body included)."""
    model = analysis.model.free_flyer_model()
    return float(sum(inertia.mass for inertia in model.inertias))




__all__ = [
    "DEFAULT_CUTOFF_HZ",
    "EDGE_S",
    "FootForces",
    "estimate_contact_forces",
    "lowpass",
    "solve_foot_force",
    "swing_windows",
]
