"""The acceleration-free form discretized for backward-difference velocities (the
``discrete momentum`` rows of :meth:`legid.regressors.LimbRegressor.iter_discrete_momentum`)."""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from legid.base_motion import BaseMotion, window_boundaries, window_groups

if TYPE_CHECKING:
    from legid.regressors import LimbRegressor

FloatArray = NDArray[np.float64]


def rows(
    regressor: LimbRegressor,
    t: FloatArray,
    q: FloatArray,
    dq: FloatArray,
    tau: FloatArray,
    base: BaseMotion,
    *,
    window_s: float,
    chunk: int,
    columns: NDArray[np.intp] | None = None,
) -> Iterator[tuple[slice, FloatArray, FloatArray]]:
    """The acceleration-free form discretized for backward-difference velocities.

    Eq. (16) before the integration by parts reads ∫M(q) dq̇ + ∫(C q̇ + G + friction) dt =
    ∫τ dt: a Stieltjes integral in q̇ that needs velocity increments, never a differentiated
    signal, and whose noise telescopes (Σ M_k (e_{k+1} − e_k) stays O(e), not O(e/dt)). With
    the left-point rule it is exactly what a semi-implicit-Euler integrator (PyBullet)
    satisfies sample by sample, where the momentum form of
    :meth:`LimbRegressor.iter_acceleration_free` closes only to O(dt): row r of a window
    starting at sample a is
    K_r = Σ_{k=a}^{r−1} dt_k · H(q_k, q̇_k, Δq̇_k/dt_k; ω_k, Δω_k/dt_k, f_k) and
    Y_r = Σ_{k=a}^{r−1} dt_k · τ_k.

    Args: the regressor, then checked (N,) times [s] and (N, n) q, q̇, τ (``dq`` and the gyro
    are backward-difference velocities; ``base.angular_acceleration`` is not used), the
    window [s] and the chunk [samples] (``columns``: K of these standard columns only).
    Yields: (row slice, K, ∫τ) as :meth:`LimbRegressor.iter_acceleration_free`.
    """
    for terms_slice, bounds, terms, torques in step_terms(regressor, t, q, dq, tau, [base],
                                                          window_s=window_s, chunk=chunk,
                                                          columns=columns):
        yield terms_slice, windowed_sums(terms[0], bounds), windowed_sums(torques, bounds)


def step_terms(
    regressor: LimbRegressor,
    t: FloatArray,
    q: FloatArray,
    dq: FloatArray,
    tau: FloatArray,
    bases: list[BaseMotion],
    *,
    window_s: float,
    chunk: int,
    columns: NDArray[np.intp] | None = None,
) -> Iterator[tuple[slice, NDArray[np.intp], list[FloatArray], FloatArray]]:
    """The terms :func:`rows` sums, per chunk of whole windows: (slice of the samples
    start .. stop − 1, the windows' boundaries within it (W + 1,), dt_k·H_k (L, n, p) for each
    of ``bases`` (versions of the body's motion, the joints' the same) and dt_k·τ_k (L, n)).
    Other arguments as :func:`rows` (``columns``: H of these standard columns only)."""
    bounds = window_boundaries(t, window_s)
    for w, last in window_groups(bounds, chunk):
        start, stop = int(bounds[w]), int(bounds[last])
        k = slice(start, stop)  # the terms: samples start .. stop-1
        dt = np.diff(t[start:stop + 1])
        ddq_fwd = np.diff(dq[start:stop + 1], axis=0) / dt[:, None]
        steps = []
        for base in bases:
            omega = base.angular_velocity[start:stop + 1]
            steps.append(BaseMotion(omega[:-1], np.diff(omega, axis=0) / dt[:, None],
                                    base.specific_force[k]))
        rows = regressor.inverse_dynamics_many(q[k], dq[k], ddq_fwd, steps, columns)
        yield (k, bounds[w:last + 1] - start, [dt[:, None, None] * H for H in rows],
               dt[:, None] * tau[k])


def windowed_sums(terms: FloatArray, bounds: NDArray[np.intp]) -> FloatArray:
    """Running sums of ``terms`` (along axis 0) restarted at every window boundary."""
    out = np.empty_like(terms)
    for b0, b1 in itertools.pairwise(bounds):
        out[int(b0):int(b1)] = np.cumsum(terms[int(b0):int(b1)], axis=0)
    return out


def specific_force_offsets(
    regressor: LimbRegressor,
    t: FloatArray,
    q: FloatArray,
    offsets: FloatArray,
    *,
    window_s: float,
    chunk: int,
    trapezoid: bool,
    columns: NDArray[np.intp] | None = None,
) -> Iterator[tuple[slice, FloatArray]]:
    """For each of the (m, 3) specific-force offsets b (IMU axes [m/s²]), the change of the
    acceleration-free rows: of :func:`rows` (``trapezoid`` False) or of
    :meth:`LimbRegressor.iter_acceleration_free` (True, where b enters through the potential).

    Exact, since the rows are affine in the specific force: ``K(f + b) = K(f) + ΔK(b)``
    (``ImuBiasShift.specific_force_offset``). Yields (row slice, (m, rows, n, p)) in the same
    chunks as the rows (``columns``: of these standard columns only); ∫τ does not change.
    """
    bounds = window_boundaries(t, window_s)
    for w, last in window_groups(bounds, chunk):
        start, stop = int(bounds[w]), int(bounds[last])
        dt = np.diff(t[start:stop + 1])[None, :, None, None]
        if trapezoid:
            G = regressor.specific_force_rows(q[start:stop + 1], offsets, columns)
            terms = 0.5 * dt * (G[:, 1:] + G[:, :-1])
        else:
            terms = dt * regressor.specific_force_rows(q[start:stop], offsets, columns)
        out = np.empty_like(terms)
        for b0, b1 in zip(bounds[w:last], bounds[w + 1:last + 1], strict=True):
            window = slice(int(b0) - start, int(b1) - start)
            out[:, window] = np.cumsum(terms[:, window], axis=1)
        yield slice(start, stop), out
