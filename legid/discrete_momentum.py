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
    for k, bounds, dt, ddq_fwd, steps in step_inputs(t, q, dq, bases, window_s=window_s,
                                                     chunk=chunk):
        rows = regressor.inverse_dynamics_many(q[k], dq[k], ddq_fwd, steps, columns)
        yield k, bounds, [dt[:, None, None] * H for H in rows], dt[:, None] * tau[k]


#: One window group's inputs (:func:`step_inputs`).
StepInputs = tuple[slice, NDArray[np.intp], FloatArray, FloatArray, list[BaseMotion]]


def step_inputs(t: FloatArray, q: FloatArray, dq: FloatArray, bases: list[BaseMotion], *,
                window_s: float, chunk: int) -> Iterator[StepInputs]:
    """What :func:`step_terms` evaluates, per chunk of whole windows: (the terms' samples
    start .. stop − 1, the windows' boundaries within them, dt_k (L,), Δq̇_k / dt_k (L, n), and
    for each of ``bases`` the step's motion)."""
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
        yield k, bounds[w:last + 1] - start, dt, ddq_fwd, steps


#: One span's inputs to :func:`batched_step_terms`: (N,) times, (N, n) q, q̇, τ, the motions.
SpanInputs = tuple[FloatArray, FloatArray, FloatArray, FloatArray, list[BaseMotion]]


def batched_step_terms(
    regressor: LimbRegressor,
    spans: list[SpanInputs],
    *,
    window_s: float,
    chunk: int,
    columns: NDArray[np.intp] | None,
    offsets: FloatArray,
    force_columns: NDArray[np.intp] | None,
) -> Iterator[tuple[int, slice, NDArray[np.intp], list[FloatArray], FloatArray,
                    FloatArray | None]]:
    """:func:`step_terms` of several spans, and the changes :func:`specific_force_offsets`
    (left-point rule) gives for the (m, 3) ``offsets``, with the rows of consecutive window
    groups evaluated together, about ``chunk`` samples per evaluation (a log's short runs of
    moving samples would each be a small evaluation; the numbers are the same).

    Yields per window group, in order: (span index, terms' samples, windows' boundaries,
    dt_k·H_k per base, dt_k·τ_k, the (m, L, n, s) windowed specific-force changes or None).
    """
    batch: list[tuple[int, StepInputs]] = []
    size = 0
    groups = ((i, g) for i, (t, q, dq, _, bases) in enumerate(spans)
              for g in step_inputs(t, q, dq, bases, window_s=window_s, chunk=chunk))
    for i, group in itertools.chain(groups, [(-1, None)]):
        if group is not None:
            batch.append((i, group))
            size += group[0].stop - group[0].start
        if batch and (group is None or size >= chunk):
            yield from _evaluated(regressor, spans, batch, columns, offsets, force_columns)
            batch, size = [], 0


def _evaluated(regressor: LimbRegressor, spans: list[SpanInputs],
               batch: list[tuple[int, StepInputs]], columns: NDArray[np.intp] | None,
               offsets: FloatArray, force_columns: NDArray[np.intp] | None
               ) -> Iterator[tuple[int, slice, NDArray[np.intp], list[FloatArray], FloatArray,
                                   FloatArray | None]]:
    """The window groups of ``batch`` evaluated in one call, split back."""
    q = np.concatenate([spans[i][1][g[0]] for i, g in batch])
    dq = np.concatenate([spans[i][2][g[0]] for i, g in batch])
    ddq = np.concatenate([g[3] for _, g in batch])
    steps = [BaseMotion(*(np.concatenate([getattr(g[4][j], name) for _, g in batch])
                          for name in ("angular_velocity", "angular_acceleration",
                                       "specific_force")))
             for j in range(len(batch[0][1][4]))]
    rows = regressor.inverse_dynamics_many(q, dq, ddq, steps, columns)
    G = regressor.specific_force_rows(q, offsets, force_columns) if len(offsets) else None
    at = 0
    for i, (k, bounds, dt, _, _) in batch:
        part = slice(at, at + k.stop - k.start)
        at = part.stop
        changes = None
        if G is not None:
            terms = dt[None, :, None, None] * G[:, part]
            changes = np.empty_like(terms)
            for b0, b1 in itertools.pairwise(bounds):
                changes[:, int(b0):int(b1)] = np.cumsum(terms[:, int(b0):int(b1)], axis=1)
        yield (i, k, bounds, [dt[:, None, None] * H[part] for H in rows],
               dt[:, None] * spans[i][3][k], changes)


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
