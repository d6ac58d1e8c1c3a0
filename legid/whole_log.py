"""The whole log as one block: read once, conditioned once, in memory (``legid.pipeline``)."""

from __future__ import annotations

import os
from collections.abc import Iterator

from legid.analysis import Conditioned
from legid.blocks import Block
from legid.options import AnalysisOptions, velocity_convention
from legid.schema import VelocityConvention
from legid.setup import (
    condition_explained,
    filter_cutoffs,
    limb_joints,
    read_log,
    topic_map,
)
from legid.survey import Survey


class WholeLogBlocks:
    """A log read and conditioned whole: one block that spans it (a :class:`BlockSource`).

    Attributes:
        first: the recording and its conditioned signals (the whole log).
        whole: the same (a whole log is in memory).
        block_samples: None (one block).
        rate_hz: the conditioned sample rate [Hz].
        velocity_convention: the convention the signals were conditioned with.
    """

    block_samples: int | None = None

    def __init__(self, path: str | os.PathLike[str], options: AnalysisOptions) -> None:
        recording = read_log(path, topic_map(options))
        self.velocity_convention: VelocityConvention = velocity_convention(
            options.velocity, recording.metadata)
        signals = condition_explained(
            recording, kind=options.filter, settings=options.filter_settings,
            velocity_convention=self.velocity_convention,
            joint_groups=limb_joints(recording, options), cutoffs=filter_cutoffs(options))
        self.first = Conditioned(recording, signals)
        self.whole: Conditioned | None = self.first
        self.rate_hz = signals.rate_hz
        self._block = Block.whole(signals)

    def survey_blocks(self, jobs: int = 1) -> Iterator[tuple[Block, tuple[str, ...]]]:
        """The one block, with the reader's warnings (``jobs``: unused, one block)."""
        yield self._block, self.first.recording.warnings

    def identify_blocks(self, survey: Survey) -> Iterator[Block]:
        """The one block again."""
        yield self._block


__all__ = ["WholeLogBlocks"]
