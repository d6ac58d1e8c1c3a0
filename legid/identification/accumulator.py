"""Streaming per-joint thin-QR state of a limb's least-squares problem.

For every joint ``s`` the accumulator keeps the upper-triangular factor ``R_s`` of the augmented
matrix ``[W_s | y_s]`` (``W_s`` the joint's regressor rows, ``y_s`` its targets), so that for any
parameter vector ``x``::

    ||W_s x - y_s||² = ||R_s [x; -1]||²

holds exactly: every solve (direct, E-B, any subset of columns, any right-hand-side substitution)
and every residual is computed from ``R_s`` without the rows, and condition numbers are those of
``W_s`` itself (no normal equations, so they are not squared).

The rows are also kept as consecutive *batches* (a factor per batch of ``batch_rows`` rows), from
which :mod:`legid.identification.uncertainty` computes an autocorrelation-robust covariance
(delete-a-batch jackknife). With ``block_rows=None`` the batch length adapts to the log: it starts
at 16 rows and doubles (merging neighbouring batches) whenever more than 40 batches exist, so the
memory is bounded by ``41 · n · (n_b + 1)²`` floats whatever the log length.

Per-joint rows: :meth:`LimbAccumulator.add` optionally takes a row mask (N, n) — joint s's
equation of a sample enters ``R_s`` only where the mask is True (``legid.sample_selection``
chooses the rows per joint). A masked-out row is added as a zero row, which leaves ``R_s`` exactly
as if it had been filtered out, so the batches stay batches of *samples* (the same for every
joint, chunking-invariant) and each joint counts its own rows (:attr:`LimbAccumulator.joint_rows`).

Errors in variables: :meth:`LimbAccumulator.add` optionally takes *error rows* E with
``E[ΔW_k ΔW_kᵀ] = E_k E_kᵀ`` for the (random, zero-mean) error ΔW_k of each regressor row (e.g. the
encoder's quantisation propagated through the differentiation filter). Their Gram matrices
``D = Σ_k E_k E_kᵀ`` are kept per batch alongside the factors (:meth:`batch_error_grams`), so that
solvers can subtract the expected ``ΔWᵀΔW`` (corrected least squares) in the estimate and in
every jackknife replicate.
"""

from __future__ import annotations

import sys

import numpy as np
from numpy.typing import NDArray

from legid.errors import IdentificationError
from legid.identification.factors import merge_factors, merge_pairs
from legid.identification.factors import triangular as _triangular
from legid.identification.factors import triangular_transposed as _triangular_transposed
from legid.identification.factors import updated_factor as _updated_factor

FloatArray = NDArray[np.float64]

_AUTO_FIRST_BLOCK_ROWS = 16
_AUTO_MAX_BLOCKS = 40
#: Most batches a pooled accumulator keeps (those of 8 logs at the adaptive maximum).
POOLED_MAX_BLOCKS = 8 * _AUTO_MAX_BLOCKS


def _augmented(W: FloatArray, y: FloatArray, keep: NDArray[np.bool_] | None, lo: int, hi: int
               ) -> FloatArray:
    """(n, n_b + 1, hi − lo): ``[W_s | y_s]`` of the samples lo .. hi − 1 per joint, stored
    transposed (``factors.triangular_transposed``), masked rows zero."""
    n, p = W.shape[1], W.shape[2]
    out = np.empty((n, p + 1, hi - lo))
    out[:, :p] = np.transpose(W[lo:hi], (1, 2, 0))
    out[:, p] = y[lo:hi].T
    if keep is not None and not keep[lo:hi].all():
        np.swapaxes(out, 1, 2)[~keep[lo:hi].T] = 0.0
    return out


def _transposed_batches(W: FloatArray, y: FloatArray, keep: NDArray[np.bool_] | None,
                        lo: int, count: int, size: int) -> FloatArray:
    """(count, n, n_b + 1, size): ``[W_s | y_s]`` of ``count`` batches of ``size`` samples from
    ``lo``, each joint's batch transposed (``factors.triangular_transposed``), masked rows zero."""
    n, p = W.shape[1], W.shape[2]
    if count == 0:
        return np.empty((0, n, p + 1, 0))
    hi = lo + count * size
    out = np.empty((count, n, p + 1, size))
    out[:, :, :p] = np.transpose(W[lo:hi].reshape(count, size, n, p), (0, 2, 3, 1))
    out[:, :, p] = np.transpose(y[lo:hi].reshape(count, size, n), (0, 2, 1))
    if keep is not None and not keep[lo:hi].all():
        dropped = ~np.transpose(keep[lo:hi].reshape(count, size, n), (0, 2, 1))
        np.swapaxes(out, 2, 3)[dropped] = 0.0
    return out


class LimbAccumulator:
    """Per-joint streaming state of ``W_b δ_b = Y`` for one limb.

    Args:
        n_joints: n, joints of the limb (joint s's equation is row s of every sample).
        n_params: n_b, base parameters (columns of ``W_b``).
        block_rows: rows (samples) per batch of the robust covariance. ``None`` adapts it to
            the log (bounded memory, 20–40 batches); a fixed value keeps ``N / block_rows``
            batches and should exceed the residuals' correlation length several times.
        batches: False keeps one factor of all rows and no batches: for an estimate without a
            jackknife (the IMU-bias re-runs), one factorization per :meth:`add`.
    """

    def __init__(self, n_joints: int, n_params: int, *, block_rows: int | None = None,
                 batches: bool = True) -> None:
        if n_joints < 1 or n_params < 1:
            raise IdentificationError(
                f"a limb needs at least one joint and one parameter, got n_joints={n_joints}, "
                f"n_params={n_params}; check the regressor's shape"
            )
        if block_rows is not None and block_rows < 1:
            raise IdentificationError(
                f"block_rows must be a positive number of samples, got {block_rows}; "
                "pass None to choose it automatically"
            )
        self.n_joints = n_joints
        self.n_params = n_params
        self._auto = block_rows is None and batches
        self._batched = batches
        self._block_rows = _AUTO_FIRST_BLOCK_ROWS if block_rows is None else block_rows
        if not batches:
            self._block_rows = sys.maxsize
        self._support = np.zeros((n_joints, n_params + 1), dtype=bool)
        self._support[:, -1] = True  # the targets
        k = n_params + 1
        self._blocks: list[FloatArray] = []
        self._current = np.zeros((n_joints, k, k))
        self._current_rows = 0
        self._n_samples = 0
        self._joint_rows = np.zeros(n_joints, dtype=np.int64)
        self._error_blocks: list[FloatArray] = []
        self._current_error = np.zeros((n_joints, n_params, n_params))
        self._has_errors = False

    @property
    def n_samples(self) -> int:
        """N, samples added so far (rows per joint)."""
        return self._n_samples

    @property
    def joint_rows(self) -> NDArray[np.int64]:
        """(n,) rows added per joint (the samples whose row mask was True for it)."""
        return self._joint_rows.copy()

    @property
    def block_rows(self) -> int:
        """Current batch length [samples]."""
        return self._block_rows

    def add(self, W_b: FloatArray, Y: FloatArray, errors: FloatArray | None = None,
            mask: NDArray[np.bool_] | None = None, *,
            error_samples: NDArray[np.intp] | None = None) -> None:
        """Add a chunk of samples.

        Args:
            W_b: (N, n, n_b) base-parameter regressor rows, joint s's row is ``W_b[:, s, :]``.
            Y: (N, n) targets (torques [N·m] or their integrals [N·m·s]).
            errors: (N, n, n_b, m) error rows: ``E[ΔW[k, s] ΔW[k, s]ᵀ] = E[k, s] E[k, s]ᵀ``
                for the zero-mean error of every regressor row (None: exact regressor).
            mask: (N, n) which rows to use, joint s's at sample k where ``mask[k, s]`` (None:
                every row). Masked-out rows (their values may be NaN) add nothing but still
                count as samples of the batches.
            error_samples: (M,) increasing samples of the chunk that ``errors`` (M, n, n_b, m)
                are the error rows of, the others' being zero (None: ``errors`` has one per
                sample).
        """
        W = np.asarray(W_b, dtype=np.float64)
        y = np.asarray(Y, dtype=np.float64)
        n, p = self.n_joints, self.n_params
        if W.ndim != 3 or W.shape[1:] != (n, p) or y.shape != (W.shape[0], n):
            raise IdentificationError(
                f"expected W_b of shape (N, {n}, {p}) and Y of shape (N, {n}), got "
                f"{W.shape} and {y.shape}; pass sample-major chunks of one limb"
            )
        keep = None
        if mask is not None:
            keep = np.asarray(mask, dtype=bool)
            if keep.shape != y.shape:
                raise IdentificationError(
                    f"expected a row mask of shape {y.shape} (one per sample and joint), got "
                    f"{keep.shape}; pass the (N, n) selection of legid.sample_selection"
                )
        N = W.shape[0]
        if not self._batched and errors is None:
            self._add_to_factor(W, y, keep)
            return
        # The batch length and the open batch's rows once this chunk is in (_double_blocks).
        size, blocks, current = self._block_rows, len(self._blocks), self._current_rows
        while self._auto and (self._n_samples + N) > _AUTO_MAX_BLOCKS * size:
            current += size * (blocks % 2)
            blocks, size = blocks // 2, 2 * size
        # [W_s | y_s] per joint, masked-out rows zero, stored transposed as LAPACK factors them
        # (``triangular_transposed``): one copy of the rows.
        start = min(N, size - current) if self._batched and current else 0
        full = (N - start) // size if self._batched else 0
        stop = start + full * size
        head, tail = _augmented(W, y, keep, 0, start), _augmented(W, y, keep, stop, N)
        batches = _transposed_batches(W, y, keep, start, full, size)
        if not all(np.all(np.isfinite(part)) for part in (head, batches, tail)):
            raise IdentificationError(
                "regressor rows or targets contain NaN or inf; trim or mask the samples "
                "where the signals are undefined (filter start-up, gaps) before identifying"
            )
        if N == 0:
            return
        E = None
        samples: NDArray[np.intp] = np.arange(N)
        if errors is not None:
            E = np.asarray(errors, dtype=np.float64)
            if error_samples is not None:
                samples = np.asarray(error_samples, dtype=np.intp)
            M = samples.shape[0]
            if (E.ndim != 4 or E.shape[:3] != (M, n, p) or not np.all(np.isfinite(E))
                    or (M and (samples[0] < 0 or samples[-1] >= N
                               or np.any(np.diff(samples) <= 0)))):
                raise IdentificationError(
                    f"expected finite error rows of shape ({M}, {n}, {p}, m) at increasing "
                    f"samples of the chunk's {N}, got {E.shape}; pass one error row per "
                    "regressor row, or the samples they belong to"
                )
            if keep is not None and not keep.all():
                E = np.where(keep[samples, :, None, None], E, 0.0)
            self._has_errors = True

        def gram(lo: int, hi: int) -> FloatArray:
            if E is None or hi <= lo:
                return np.zeros((n, p, p))
            a, b = np.searchsorted(samples, (lo, hi))
            part = E[a:b]
            part = part[np.any(part != 0.0, axis=(1, 2, 3))]  # rows without error add nothing
            # (K, n, p, m) -> (n, p, K·m): one BLAS product per joint, Σ_k E_k E_kᵀ.
            flat = np.transpose(part, (1, 2, 0, 3)).reshape(n, p, -1)
            return np.asarray(flat @ np.transpose(flat, (0, 2, 1)))

        while self._auto and (self._n_samples + N) > _AUTO_MAX_BLOCKS * self._block_rows:
            self._double_blocks()
        assert (self._block_rows, self._current_rows) == (size, current) or not self._batched
        if not self._batched:
            self._add_augmented(np.swapaxes(tail, 1, 2))
            self._current_error = self._current_error + gram(0, N)
            self._n_samples += N
            self._joint_rows += N if keep is None else keep.sum(axis=0)
            return
        if start:  # top up the open batch
            self._current = _triangular_transposed(
                np.concatenate([np.swapaxes(self._current, 1, 2), head], axis=2), scratch=True)
            self._current_error = self._current_error + gram(0, start)
            self._current_rows += start
            if self._current_rows == size:
                self._blocks.append(self._current)
                self._error_blocks.append(self._current_error)
                self._current = np.zeros_like(self._current)
                self._current_error = np.zeros((n, p, p))
                self._current_rows = 0
        if full:  # whole batches, each factored where it lies
            self._blocks.extend(_triangular_transposed(batches, scratch=True))
            for b in range(full):
                self._error_blocks.append(gram(start + b * size, start + (b + 1) * size))
        if stop < N:  # the open batch is empty here
            self._current = _triangular_transposed(tail, scratch=True)
            self._current_error = gram(stop, N)
            self._current_rows = N - stop
        self._n_samples += N
        self._joint_rows += N if keep is None else keep.sum(axis=0)

    def _add_to_factor(self, W: FloatArray, y: FloatArray, keep: NDArray[np.bool_] | None
                       ) -> None:
        """Update the one factor (no batches) with the rows ``W`` (N, n, n_b), targets ``y``
        (N, n) and row mask ``keep`` (N, n) (None: every row), joint by joint: each joint's kept
        rows are copied once, ``[W_s | y_s]``, and factored with the old factor on the joint's
        support (:func:`_updated_factor`)."""
        n, p = self.n_joints, self.n_params
        counts = np.full(n, W.shape[0]) if keep is None else keep.sum(axis=0)
        for s in range(n):
            if counts[s] == 0:
                continue
            rows = np.empty((counts[s], p + 1))
            if keep is None:
                rows[:, :p], rows[:, p] = W[:, s], y[:, s]
            else:
                rows[:, :p], rows[:, p] = W[keep[:, s], s], y[keep[:, s], s]
            gram = rows.T @ rows
            diagonal = np.diagonal(gram)
            if not np.all(np.isfinite(diagonal)) and not np.all(np.isfinite(rows)):
                raise IdentificationError(
                    "regressor rows or targets contain NaN or inf; trim or mask the samples "
                    "where the signals are undefined (filter start-up, gaps) before identifying"
                )
            self._support[s] |= diagonal != 0.0
            self._current[s] = _updated_factor(self._current[s], rows, gram, self._support[s])
        self._n_samples += W.shape[0]
        self._current_rows += W.shape[0]
        self._joint_rows += counts

    def _add_augmented(self, aug: FloatArray) -> None:
        """Update the one factor with ``aug`` (n, N, n_b + 1), the rows with their error rows'
        masks applied (the general path of :meth:`add`)."""
        for s in range(self.n_joints):
            gram = aug[s].T @ aug[s]
            self._support[s] |= np.diagonal(gram) != 0.0
            self._current[s] = _updated_factor(self._current[s], aug[s], gram, self._support[s])
        self._current_rows += aug.shape[1]

    def _double_blocks(self) -> None:
        """Merge neighbouring batches pairwise; the batch length doubles."""
        if len(self._blocks) % 2 == 1:
            last = self._blocks.pop()
            self._current = merge_factors(np.stack([last, self._current]))
            self._current_error = self._error_blocks.pop() + self._current_error
            self._current_rows += self._block_rows
        self._blocks = list(merge_pairs(np.stack(self._blocks))) if self._blocks else []
        self._error_blocks = [
            self._error_blocks[i] + self._error_blocks[i + 1]
            for i in range(0, len(self._error_blocks), 2)
        ]
        self._block_rows *= 2

    @classmethod
    def pooled(cls, parts: list[LimbAccumulator], *, errors: bool = True) -> LimbAccumulator:
        """One accumulator of the rows of ``parts`` (e.g. one per log) taken in order.

        Each part's batches are merged pairwise up to the longest batch length of the parts,
        and the batches are then listed one part after the other: the jackknife deletes a
        batch of one log at a time, with the batch length each log would have alone (pooling
        logs of one length keeps it), and the factors over all rows are those of the stacked
        rows. Adaptive parts keep at most :data:`POOLED_MAX_BLOCKS` batches (then doubled).
        ``errors=False`` leaves the parts' error Grams out (an exact-regressor accumulator).
        """
        if not parts:
            raise IdentificationError("no accumulator to pool; give at least one")
        first = parts[0]
        if any((p.n_joints, p.n_params) != (first.n_joints, first.n_params) for p in parts):
            raise IdentificationError(
                "the accumulators to pool have different shapes "
                f"{sorted({(p.n_joints, p.n_params) for p in parts})}: pool one limb's rows "
                "with the same base parameters"
            )
        if not all(p._batched for p in parts):  # an estimate only: one factor of all rows
            out = cls(first.n_joints, first.n_params, batches=False)
            used = [p for p in parts if p.n_samples]
            out._current = merge_factors(np.stack([p.triangular_factors() for p in used]))
            out._current_rows = out._n_samples = sum(p.n_samples for p in used)
            out._joint_rows = sum((p._joint_rows for p in used), out._joint_rows)
            out._support[:] = True
            if errors and any(p.has_errors for p in used):
                out._current_error = sum(p.batch_error_grams().sum(axis=0) for p in used)
                out._has_errors = True
            return out
        auto = all(p._auto for p in parts)
        out = cls(first.n_joints, first.n_params, block_rows=None if auto else first.block_rows)
        size = max(p.block_rows for p in parts)
        for part in parts:
            if part.n_samples == 0:
                continue
            copy = cls(part.n_joints, part.n_params)
            copy.__dict__.update({k: list(v) if isinstance(v, list) else v
                                  for k, v in part.__dict__.items()})
            while copy._block_rows < size:
                copy._double_blocks()
            out._blocks.extend(copy.batch_factors())
            grams = copy.batch_error_grams()
            out._error_blocks.extend(grams if errors else np.zeros_like(grams))
            out._n_samples += copy.n_samples
            out._joint_rows += copy._joint_rows
            out._has_errors = errors and (out._has_errors or copy._has_errors)
        out._block_rows = size
        while auto and len(out._blocks) > POOLED_MAX_BLOCKS:
            out._double_blocks()
        return out

    def transformed(self, T: FloatArray) -> LimbAccumulator:
        """The accumulator of the rows ``W T`` (T (n_b, m)): every batch's factor is
        ``R [T 0; 0 1]`` made triangular again and every error Gram ``Tᵀ D T``, exact to
        round-off (``‖W T x − y‖ = ‖R [T x; −1]‖``); the counts and batches are kept. For
        columns that are linear maps of accumulated ones (``legid.accel_bias``)."""
        T = np.asarray(T, dtype=np.float64)
        p, m = self.n_params, T.shape[1]
        if T.shape[0] != p:
            raise IdentificationError(f"expected a ({p}, m) column map, got {T.shape}")
        full = np.zeros((p + 1, m + 1))
        full[:p, :m] = T
        full[p, m] = 1.0

        def factor(r: FloatArray) -> FloatArray:
            return _triangular(r @ full)

        def gram(d: FloatArray) -> FloatArray:
            return np.asarray(np.transpose(T) @ d @ T)

        out = LimbAccumulator(self.n_joints, m, batches=self._batched)
        out.__dict__.update(self.__dict__)
        out.n_params = m
        out._blocks = list(factor(np.stack(self._blocks))) if self._blocks else []
        out._current = factor(self._current)
        out._error_blocks = [gram(d) for d in self._error_blocks]
        out._current_error = gram(self._current_error)
        out._support = np.ones((self.n_joints, m + 1), dtype=bool)
        out._joint_rows = self._joint_rows.copy()
        return out

    def batch_factors(self) -> FloatArray:
        """(K, n, n_b + 1, n_b + 1) factors of consecutive batches of rows.

        A trailing partial batch shorter than half a batch is merged into the previous one.
        """
        blocks = list(self._blocks)
        if self._current_rows > 0:
            if blocks and self._current_rows < self._block_rows / 2:
                blocks[-1] = merge_factors(np.stack([blocks[-1], self._current]))
            else:
                blocks.append(self._current)
        if not blocks:
            raise IdentificationError(
                "no samples were added to the limb's accumulator; call add() with regressor rows "
                "before solving"
            )
        return np.stack(blocks)

    @property
    def has_errors(self) -> bool:
        """True when error rows were added (see :meth:`batch_error_grams`)."""
        return self._has_errors

    def batch_error_grams(self) -> FloatArray:
        """(K, n, n_b, n_b) ``Σ_k E_k E_kᵀ`` per batch and joint, aligned with
        :meth:`batch_factors` (zeros when no error rows were added)."""
        blocks = list(self._error_blocks)
        if self._current_rows > 0:
            if blocks and self._current_rows < self._block_rows / 2:
                blocks[-1] = blocks[-1] + self._current_error
            else:
                blocks.append(self._current_error)
        if not blocks:
            raise IdentificationError(
                "no samples were added to the limb's accumulator; call add() with regressor rows "
                "before solving"
            )
        return np.stack(blocks)

    def triangular_factors(self) -> FloatArray:
        """(n, n_b + 1, n_b + 1) factor ``R_s`` of ``[W_s | y_s]`` over all rows, per joint."""
        return merge_factors(self.batch_factors())

    def column_norms(self) -> FloatArray:
        """(n, n_b) Euclidean norm of every regressor column in every joint's rows."""
        factors = self.triangular_factors()
        return np.asarray(np.linalg.norm(factors[:, :, : self.n_params], axis=1))
