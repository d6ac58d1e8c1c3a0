"""Synchronized velocity reversals: the motion the analysis can use.

``legid-analyze`` identifies from samples where the joints move faster than its `min_speed`
(0.02 rad/s), and drops the filter's half-support (0.2–0.3 s for these motions) around every
slower sample (``legid/sample_selection.py``, per joint). A series whose joints reverse at
different times leaves far fewer usable samples (``docs/results.md`` §8). So every joint of a
limb reverses at the same instants, as Table II's torques make them do: at the start of every
period (where the series is at rest) and at its middle. Joint j moves in direction d_j ∈ {±1} in
the first half of a period and −d_j in the second, at |q̇_j| ≥ ``min_speed`` outside a window
around each reversal (``rest_window_s`` around the rest, where q̇ and q̈ are both zero and the
speed grows as t²; ``reversal_window_s`` around the middle). These are linear constraints in the
series' coefficients. The criterion is computed on the samples the analysis keeps: farther than
``margin_s`` from either window.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from legid.excitation.fourier import RestingFourier, scaled_to_reach

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class ReversalPlan:
    """Where and how a limb's joints reverse.

    Attributes:
        min_speed: |q̇| floor outside the windows [rad/s].
        rest_window_s: half-width of the window around every period start [s].
        reversal_window_s: half-width of the window around every period middle [s].
        margin_s: what the analysis drops beyond a window (its filter's half-support) [s].
    """

    min_speed: float = 0.05
    rest_window_s: float = 0.4
    reversal_window_s: float = 0.12
    margin_s: float = 0.25

    def for_period(self, period_s: float) -> ReversalPlan:
        """The plan with its windows and margin capped for a short period (at most 8 %, 2.4 %
        and 5 % of it: the defaults' shares of the default 5 s period)."""
        return ReversalPlan(self.min_speed, min(self.rest_window_s, 0.08 * period_s),
                            min(self.reversal_window_s, 0.024 * period_s),
                            min(self.margin_s, 0.05 * period_s))

    def phase(self, t_s: FloatArray, period_s: float) -> tuple[FloatArray, FloatArray]:
        """Per time (T,): the sign of the first-half motion (+1 first half, −1 second half) and
        the distance [s] beyond the nearest reversal window (negative: inside one)."""
        tau = np.mod(np.asarray(t_s, dtype=np.float64), period_s)
        half = 0.5 * period_s
        sign = np.where(tau < half, 1.0, -1.0)
        to_rest = np.minimum(tau, period_s - tau) - self.rest_window_s
        to_middle = np.abs(tau - half) - self.reversal_window_s
        return sign, np.minimum(to_rest, to_middle)

    def kept(self, t_s: FloatArray, period_s: float) -> BoolArray:
        """(T,) the samples the analysis is expected to keep."""
        return np.asarray(self.phase(t_s, period_s)[1] > self.margin_s)

    def kept_share(self, period_s: float) -> float:
        """Share of a period the analysis is expected to keep."""
        t = np.linspace(0.0, period_s, 4000, endpoint=False)
        return float(np.mean(self.kept(t, period_s)))

    def speed_rows(self, fourier: RestingFourier, t_s: FloatArray, directions: FloatArray
                   ) -> tuple[FloatArray, FloatArray]:
        """G, h with G x + h ≥ 0: d_j·sign(t)·q̇_j(t) ≥ ``min_speed`` outside the windows and
        ≥ 0 inside them (no other reversal), scaled by 1/``min_speed``."""
        _, V, _ = fourier.linear_maps(t_s)
        sign, distance = self.phase(t_s, 1.0 / fourier.frequency_hz)
        floor = np.where(distance > 0, 1.0, 0.0)
        # At the rest instants themselves q̇ = 0 exactly: no constraint there.
        tau = np.mod(t_s, 1.0 / fourier.frequency_hz)
        keep = tau > 1e-9
        rows, offsets = [], []
        for j in range(fourier.n_joints):
            s = (directions[j] * sign / self.min_speed)[keep]
            rows.append(s[:, None] * V[keep, j, :])
            offsets.append(-floor[keep])
        return np.vstack(rows), np.concatenate(offsets)

    def describe(self) -> dict[str, float]:
        """JSON-ready settings."""
        return {"min_speed_rad_s": self.min_speed, "rest_window_s": self.rest_window_s,
                "reversal_window_s": self.reversal_window_s, "margin_s": self.margin_s}


def reversal_start(fourier: RestingFourier, centre: FloatArray, reach: FloatArray,
                   directions: FloatArray, rng: np.random.Generator,
                   *, perturbation: float = 0.3) -> FloatArray:
    """A start x with the plan's reversal pattern: q̇_j = d_j·A_j(sin ωt − ½ sin 2ωt) (at rest
    with q̈ = 0 at t = 0, reversing at T/2) plus random higher harmonics of relative size
    ``perturbation``, scaled so that joint j swings ``reach_j`` [rad] about ``centre_j``."""
    J, L = fourier.n_joints, fourier.harmonics
    x = np.zeros((J, fourier.per_joint))
    if L >= 2:
        x[:, L] = -0.5 * directions  # b_2; b_1 = −2 b_2 = d (solved by the series)
    if L >= 3:
        decay = 1.0 / np.arange(3, L + 1)
        x[:, 1:L] = perturbation * rng.normal(size=(J, L - 1)) * np.concatenate(([0.5], decay))
        x[:, L + 1:] = perturbation * rng.normal(size=(J, L - 2)) * decay
    return scaled_to_reach(fourier, x, centre, reach)
