"""Pass 1 over the blocks of a log: what must be known before any limb is identified.

The survey counts the conditioned samples (N, hence the identification part), keeps the stamp of
every block boundary (a streamed log's second pass cuts its blocks there), and samples — with
:class:`~legid.sampling.StrideSample`, so that a whole log and a streamed one keep the same
samples — the gyro for the body-rotation test and each limb's moving samples for its
base-parameter structure. A whole log is surveyed as one block.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from legid.blocks import Block
from legid.limb_dynamics import LimbDynamics, MotionPolicy
from legid.options import AnalysisOptions
from legid.regressors import BaseMotion
from legid.sample_selection import (
    SELECTION_LEVELS,
    Levels,
    SelectionLevel,
    joint_levels,
    usable_samples,
)
from legid.sampling import GyroValues, StrideSample, StructureValues

IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]


class Survey:
    """What pass 1 found (fed the blocks in order with :meth:`add`).

    Args:
        dynamics: limb name -> its equations (without base parameters yet), for the limbs to
            analyze.
        options: the analysis options.
        rate_hz: the analysis's sample rate [Hz].
        block_samples: the blocks of pass 2 (boundaries are kept at its multiples); None for a
            whole log.
        levels: limb -> the sample selection its structure sample follows, one level or one
            per joint (``legid.sample_selection``; default ``"margin"``, the strictest).

    Attributes:
        n_samples: conditioned samples so far.
        boundary_ns: the stamp of every global multiple of ``block_samples``.
        first_ns, last_ns: stamps of the first and last conditioned samples.
        rotation: the sampled gyro.
        structure: limb -> its sampled samples where some joint's row is used.
        force_sum, force_sq_sum, force_n: the sums of the specific force [m/s²] (3,) and of
            its squares [m²/s⁴] (3,) over the conditioned samples, and their count (the still
            body's test and gravity, ``legid.still_body``).
        level_runs: limb -> level -> per joint, the (start, stop) global runs of its moving
            samples at that selection level.
        every_runs: limb -> level -> the runs where every joint's row is selected at that
            level (the acceleration-free rows, ``legid.limb_identification``).
        warnings: the readers' warnings of every block, and the signal stage's of the first and
            last blocks (the edges of inner blocks are not the log's).
    """

    def __init__(self, dynamics: Mapping[str, LimbDynamics], options: AnalysisOptions,
                 rate_hz: float, block_samples: int | None = None,
                 levels: Mapping[str, Levels] | None = None) -> None:
        self.dynamics = dynamics
        self.levels: dict[str, tuple[SelectionLevel, ...]] = {
            name: joint_levels((levels or {}).get(name, "margin"), len(d.columns))
            for name, d in dynamics.items()}
        self.options = options
        self.rate_hz = rate_hz
        self.block_samples = block_samples
        self.n_samples = 0
        self.boundary_ns: list[int] = []
        self.first_ns = 0
        self.last_ns = 0
        self.rotation: StrideSample[GyroValues] = StrideSample()
        self.structure: dict[str, StrideSample[StructureValues]] = {
            name: StrideSample() for name in dynamics}
        self.level_runs: dict[str, dict[SelectionLevel, list[list[tuple[int, int]]]]] = {
            name: {level: [[] for _ in d.columns] for level in SELECTION_LEVELS}
            for name, d in dynamics.items()}
        self.every_runs: dict[str, dict[SelectionLevel, list[tuple[int, int]]]] = {
            name: {level: [] for level in SELECTION_LEVELS} for name in dynamics}
        self.warnings: list[str] = []
        self.force_sum = np.zeros(3)  # Σ specific force [m/s²] over the conditioned samples
        self.force_sq_sum = np.zeros(3)  # Σ of its squares, per axis [m²/s⁴]
        self.force_n = 0

    def add(self, block: Block, reader_warnings: Sequence[str] = ()) -> None:
        """Survey the next block's core."""
        self.warnings.extend(reader_warnings)
        if self.n_samples == 0 or block.last:
            self.warnings.extend(block.signals.warnings)
        core = block.core
        signals = block.signals
        t = signals.t_ns[core]
        g = self.n_samples + np.arange(t.shape[0])
        if self.block_samples is not None:
            self.boundary_ns.extend(int(x) for x in t[g % self.block_samples == 0])
        if self.n_samples == 0:
            self.first_ns = int(t[0])
        self.n_samples += t.shape[0]
        self.last_ns = int(t[-1])
        if signals.omega is not None:
            self.rotation.add(g, GyroValues(signals.omega[core]))
        if signals.specific_force is not None:
            force = signals.specific_force[core]
            self.force_sum += force.sum(axis=0)
            self.force_sq_sum += np.einsum("ij,ij->j", force, force)
            self.force_n += t.shape[0]
        for name, dynamics in self.dynamics.items():
            for level in SELECTION_LEVELS:
                masks = usable_samples(signals, dynamics.columns, limb=name,
                                       options=self.options, rate_hz=self.rate_hz,
                                       level=level)[core]
                every = masks.all(axis=1)
                for runs, mask in [*zip(self.level_runs[name][level], masks.T, strict=True),
                                   (self.every_runs[name][level], every)]:
                    padded = np.concatenate(([False], mask, [False])).astype(np.int8)
                    edges = np.flatnonzero(np.diff(padded))
                    runs.extend((int(g[0] + a), int(g[0] + b))
                                for a, b in zip(edges[::2], edges[1::2], strict=True))
            used = np.asarray(usable_samples(
                signals, dynamics.columns, limb=name, options=self.options,
                rate_hz=self.rate_hz, level=self.levels[name])[core])
            rows = np.flatnonzero(used.any(axis=1))  # the moving samples, in the core
            used = used[rows]
            rows = rows + core.start  # local rows of the moving samples

            def values(kept: IntArray, dynamics: LimbDynamics = dynamics,
                       rows: IntArray = rows, used: BoolArray = used) -> StructureValues:
                return dynamics.structure_values(signals, rows[kept], used[kept])

            self.structure[name].add(rows - core.start + g[0], values)

    def use_still_body(self, dynamics: Mapping[str, LimbDynamics], motion: MotionPolicy
                       ) -> None:
        """Take the limbs' equations with a still body's ``motion`` (``legid.still_body``)
        without a second pass: only the structure sample's body motion depends on it."""
        self.dynamics = dynamics

        def fixed(values: StructureValues) -> StructureValues:
            return dataclasses.replace(values, motion=BaseMotion.fixed(
                values.q.shape[0], specific_force=motion.up_in_imu))

        for sample in self.structure.values():
            sample.map_values(fixed)

    def moving_identification(self, limb: str, n_identification: int,
                              level: Levels | None = None) -> IntArray:
        """(n,) moving samples of each joint of ``limb`` in the identification part (at
        ``level``, one or one per joint; None: the limb's own)."""
        levels = joint_levels(level or self.levels[limb], len(self.dynamics[limb].columns))
        return np.array([
            sum(max(0, min(b, n_identification) - a)
                for a, b in self.level_runs[limb][lv][s])
            for s, lv in enumerate(levels)], dtype=np.int64)

    def kept(self, limb: str, n_identification: int) -> dict[SelectionLevel, IntArray]:
        """Level -> (n,) identification samples each joint of ``limb`` keeps at it."""
        return {level: self.moving_identification(limb, n_identification, level)
                for level in SELECTION_LEVELS}

    def kept_every(self, limb: str, n_identification: int) -> dict[SelectionLevel, int]:
        """Level -> identification samples of ``limb`` where every joint's row is selected."""
        return {level: sum(max(0, min(b, n_identification) - a)
                           for a, b in self.every_runs[limb][level])
                for level in SELECTION_LEVELS}

    def duration_s(self) -> float:
        """Time the conditioned samples span [s]."""
        return (self.last_ns - self.first_ns) * 1e-9 if self.n_samples > 1 else 0.0


__all__ = ["Survey"]
