"""Detect an unstable or chattering simulation while it records (issue 15 item 1).

Checked on every block of samples, so that a bad run stops early and no log is written:

- **chattering**: a joint's velocity changes sign at more than :data:`MAX_FLIP_SHARE` of
  consecutive samples in a block, counting only samples faster than :data:`VELOCITY_FLOOR` plus
  :data:`KICK_FACTOR` times the joint's explicit Coulomb kick f_c·h / I (the dither of an
  explicit f_c·sgn(q̇) about rest, which the analyzer's model reproduces exactly); a real
  motion reverses a few times per second, a chattering joint at every step;
- **energy from friction**: the dissipative torques the simulator applies explicitly
  (−f_v q̇ − f_c sgn(q̇) − f_o, held over a sample) must take energy out: their work
  Σ τ_f·Δq over a block on a joint (samples faster than the chattering floor) above
  :data:`ENERGY_SLACK` of the motor's work there means the integration injects energy (an
  explicit damper too stiff for the time step);
- **runaway velocity**: a non-finite state, a joint moving more than :data:`MAX_STEP_ANGLE`
  in one sample, or faster than :data:`SPEED_FACTOR` times the drive's fastest commanded
  velocity (when the drive commands a motion).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from legid.errors import SimulationError

FloatArray = NDArray[np.float64]

MAX_FLIP_SHARE = 0.1  # [-] of consecutive sample pairs in a block
VELOCITY_FLOOR = 1e-3  # [rad/s] slower samples do not count as reversals
KICK_FACTOR = 3.0  # [-] nor samples within this many Coulomb kicks of rest
ENERGY_SLACK = 1e-3  # [-] share of the motor's |work| friction may appear to give back
ENERGY_FLOOR = 1e-9  # [J]
MAX_STEP_ANGLE = 0.1  # [rad] per sample
SPEED_FACTOR = 3.0  # [-] times the commanded peak speed (plus SPEED_MARGIN)
SPEED_MARGIN = 1.0  # [rad/s]

__all__ = ["StabilityMonitor"]


class StabilityMonitor:
    """Checks blocks of a recording as they are simulated.

    Args:
        names: joint names (J,).
        dt: sample period [s].
        fv, fc, fo: (J,) friction the simulator applies explicitly [N·m·s/rad, N·m, N·m]
            (``fc`` zero when Coulomb friction is a stiction motor, which cannot add energy).
        commanded_speed: (J,) the drive's peak commanded |q̇| [rad/s], or None (open-loop
            torques, gait controllers: no commanded motion to compare with).
        coulomb_kick: (J,) explicit Coulomb kick per step [rad/s] (None: zeros).
        advice: what to change, appended to every message.
    """

    def __init__(
        self,
        names: Sequence[str],
        dt: float,
        fv: FloatArray,
        fc: FloatArray,
        fo: FloatArray,
        *,
        commanded_speed: FloatArray | None,
        coulomb_kick: FloatArray | None = None,
        advice: str,
    ) -> None:
        self._names = tuple(names)
        self._dt = dt
        self._fv, self._fc, self._fo = fv, fc, fo
        self._speed = commanded_speed
        kick = np.zeros(len(self._names)) if coulomb_kick is None else coulomb_kick
        self._floor = VELOCITY_FLOOR + KICK_FACTOR * kick
        self._advice = advice

    def check(self, k0: int, q: FloatArray, dq: FloatArray, tau: FloatArray) -> None:
        """Check samples k0 .. k0 + m of one block: (m + 1, J) q [rad], dq [rad/s] and the
        (m, J) motor torques [N·m] of the steps between them.

        Raises:
            SimulationError: the block shows an unstable simulation (one line, with advice).
        """
        t0, t1 = k0 * self._dt, (k0 + len(tau)) * self._dt
        where = f"between t = {t0:.2f} and {t1:.2f} s"
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(dq))):
            bad = int(np.flatnonzero(~np.all(np.isfinite(q) & np.isfinite(dq), axis=0))[0])
            self._fail(f"joint {self._names[bad]}'s state became non-finite {where}")
        step = np.abs(np.diff(q, axis=0))
        if step.size and float(step.max()) > MAX_STEP_ANGLE:
            j = int(np.argmax(step.max(axis=0)))
            self._fail(f"joint {self._names[j]} moved {float(step[:, j].max()):.2f} rad in one "
                       f"sample {where} (runaway velocity {float(np.abs(dq[:, j]).max()):.0f} "
                       "rad/s)")
        if self._speed is not None:
            limit = SPEED_FACTOR * self._speed + SPEED_MARGIN
            over = np.abs(dq).max(axis=0) > limit
            if np.any(over):
                j = int(np.flatnonzero(over)[0])
                self._fail(f"joint {self._names[j]} reached {float(np.abs(dq[:, j]).max()):.1f} "
                           f"rad/s {where}, beyond the {float(self._speed[j]):.2f} rad/s the "
                           "excitation commands")
        if len(dq) > 2:
            a, b = dq[:-1], dq[1:]
            counted = (np.abs(a) > self._floor) & (np.abs(b) > self._floor)
            flips = (np.sign(a) != np.sign(b)) & counted
            share = flips.sum(axis=0) / max(len(a), 1)
            if np.any(share > MAX_FLIP_SHARE):
                j = int(np.argmax(share))
                rms = float(np.sqrt(np.mean(dq[:, j] ** 2)))
                self._fail(f"joint {self._names[j]}'s velocity changes sign at "
                           f"{100 * share[j]:.1f} % of consecutive samples {where} (chattering; "
                           f"velocity RMS {rms:.3g} rad/s over a {float(np.ptp(q[:, j])):.3g} "
                           "rad span)")
        if len(tau):
            v = dq[:-1]
            friction = -self._fv * v - self._fc * np.sign(v) - self._fo
            dq_step = np.diff(q, axis=0)
            # samples about rest are the dither of explicit Coulomb friction: not counted
            moving = (np.abs(v) > self._floor) & (np.abs(dq[1:]) > self._floor)
            given = (friction * dq_step * moving).sum(axis=0)  # > 0: friction put energy in
            motor = np.abs(tau * dq_step).sum(axis=0)
            bad = given > ENERGY_SLACK * motor + ENERGY_FLOOR
            if np.any(bad):
                j = int(np.flatnonzero(bad)[0])
                self._fail(f"friction did +{float(given[j]):.3g} J of work on joint "
                           f"{self._names[j]} {where} (energy grows without input: the time step "
                           "is too long for this friction and inertia)")

    def _fail(self, what: str) -> None:
        raise SimulationError(f"the simulation is unstable: {what}; {self._advice}")
