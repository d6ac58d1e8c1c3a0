"""Triangular factors of row sets: Householder (batched), their merge, and the Cholesky QR 2
update of a factor by new rows (``legid.identification.accumulator``'s building blocks)."""

from __future__ import annotations

import functools

import numpy as np
from numpy.typing import NDArray
from scipy.linalg.lapack import dgeqrf, dgeqrf_lwork, dpotrf, dtrcon, dtrtri

FloatArray = NDArray[np.float64]


def triangular(stacked: FloatArray) -> FloatArray:
    """Batched R factor of ``stacked`` (..., m, k), padded with zero rows to (..., k, k)."""
    return triangular_transposed(np.swapaxes(stacked, -1, -2))


@functools.lru_cache(maxsize=256)
def _lwork(m: int, k: int) -> int:
    """dgeqrf's optimal workspace for an (m, k) matrix (the query ``np.linalg.qr`` makes)."""
    return max(1, int(dgeqrf_lwork(m, k)[0]))


@functools.lru_cache(maxsize=256)
def _below_diagonal(m: int, k: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """The indices of an (m, k) matrix's entries below its diagonal."""
    rows, cols = np.tril_indices(m, -1, k)
    return rows, cols


def triangular_transposed(columns: FloatArray, *, scratch: bool = False) -> FloatArray:
    """:func:`triangular` of matrices stored transposed: ``columns`` (..., k, m) holds each
    (m, k) matrix column by column, as LAPACK reads it, so ``dgeqrf`` factors it in place
    without the copy ``np.linalg.qr`` makes of row-major matrices (the same LAPACK call on the
    same numbers: the same factor, bit for bit). ``scratch``: ``columns`` (C-contiguous) may
    be overwritten, no copy. Returns (..., k, k)."""
    *lead, k, m = columns.shape
    in_place = scratch and columns.flags.c_contiguous
    flat = (columns if in_place else np.array(columns, order="C")).reshape(-1, k, m)
    out = np.zeros((flat.shape[0], k, k))
    if m == 0:
        return out.reshape(*lead, k, k)
    lwork = _lwork(m, k)
    top = min(m, k)
    for i, matrix in enumerate(flat):
        out[i, :top] = dgeqrf(matrix.T, lwork=lwork, overwrite_a=1)[0][:top]
    rows, cols = _below_diagonal(top, k)  # the reflectors dgeqrf leaves: what triu clears
    out[:, rows, cols] = 0.0
    return out.reshape(*lead, k, k)


#: Largest condition number of stacked rows (columns scaled to unit norm) that
#: :func:`updated_factor` factors by Cholesky QR 2 (exact to round-off below ε^(-1/2) ≈ 7e7,
#: Yamamoto et al. 2015; two Gram products, BLAS 3, about three times faster than Householder
#: for these shapes); above it, Householder.
CHOLESKY_QR_MAX_CONDITION = 1e6


def merge_pairs(factors: FloatArray) -> FloatArray:
    """:func:`merge_factors` of each pair of ``factors`` (2P, n, k, k): (P, n, k, k), in one
    call (the same factors as pair by pair)."""
    pairs, n, k = factors.shape[0] // 2, factors.shape[1], factors.shape[-1]
    stacked = np.transpose(factors.reshape(pairs, 2, n, k, k), (0, 2, 4, 1, 3))
    return triangular_transposed(stacked.reshape(pairs, n, k, 2 * k), scratch=True)


def merge_factors(factors: FloatArray) -> FloatArray:
    """Combine triangular factors (B, n, k, k) of consecutive row sets into one (n, k, k)."""
    n, k = factors.shape[1], factors.shape[-1]
    return triangular_transposed(np.transpose(factors, (1, 3, 0, 2)).reshape(n, k, -1),
                                 scratch=True)


def updated_factor(factor: FloatArray, rows: FloatArray, gram: FloatArray,
                    support: NDArray[np.bool_]) -> FloatArray:
    """The (k, k) factor of ``[factor; rows]`` (``rows`` (m, k), ``gram`` its ``rowsᵀ rows``),
    on the columns of ``support`` only (the others are zero in every row so far: a joint's
    equation has no term of the bodies outside its subtree), the rest zero.

    Cholesky QR 2 (Yamamoto et al. 2015) of the stacked rows with their columns scaled to unit
    norm, when the scaled rows are well conditioned (:data:`CHOLESKY_QR_MAX_CONDITION`; the
    scaling brings a third of a limb's updates below it that were not), computed without
    stacking them: the Grams of the old factor and of the new rows add, and the second pass
    multiplies each part by the first factor's inverse. Else Householder on the stacked rows.
    Either is the factor of the stacked rows to round-off, up to the signs of its rows."""
    k = gram.shape[0]
    cols = np.flatnonzero(support)
    square = np.ix_(cols, cols)
    old = factor[:, cols]  # every row: a Householder factor's rows need not vanish off support
    out = np.zeros((k, k))
    if rows.shape[0] >= cols.size:
        both = gram[square] + old.T @ old
        norms = np.sqrt(np.diagonal(both))
        if np.all(norms > 0.0) and np.all(np.isfinite(norms)):
            first, info = dpotrf(both / np.outer(norms, norms), lower=0)
            rcond, info = dtrcon(first, norm="1", uplo="U") if info == 0 else (0.0, info)
            if info == 0 and rcond * CHOLESKY_QR_MAX_CONDITION > 1.0:
                inverse, info = dtrtri(first, lower=0)
                if info == 0:
                    inverse = np.triu(inverse) / norms[:, None]  # the scaling folded in
                    spread = np.zeros((k, cols.size))
                    spread[cols] = inverse  # rows' zero columns meet zero rows: exact
                    q_rows, q_old = rows @ spread, old @ inverse  # orthonormal to ε·cond²
                    second, info = dpotrf(q_rows.T @ q_rows + q_old.T @ q_old, lower=0)
                    if info == 0:
                        out[square] = (second @ first) * norms[None, :]
                        return out
    out[square] = triangular(np.concatenate([old, rows[:, cols]]))
    return out


__all__ = ["CHOLESKY_QR_MAX_CONDITION", "merge_factors", "merge_pairs", "triangular",
           "triangular_transposed", "updated_factor"]
