"""Filters per limb and cutoffs by hand (``legid.signals.choice``, issue 14 item 1)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from legid.cli import build_parser, options_from_args
from legid.errors import OptionError, UsageError
from legid.options import AnalysisOptions
from legid.recording import JointSamples, Recording
from legid.setup import filter_cutoffs
from legid.signals import condition

RATE = 1000.0
NAMES = ("A1", "A2", "B1", "B2")


def _recording(seconds: float = 8.0) -> Recording:
    """Limb A moves at 0.8 Hz, limb B at 6 Hz; encoder-like noise 1e-5 rad."""
    t = np.arange(int(seconds * RATE)) / RATE
    rng = np.random.default_rng(0)
    q = np.stack([0.5 * np.sin(2 * np.pi * 0.8 * t), 0.3 * np.cos(2 * np.pi * 0.8 * t),
                  0.2 * np.sin(2 * np.pi * 6.0 * t), 0.1 * np.cos(2 * np.pi * 6.0 * t)], axis=1)
    q += rng.normal(0.0, 1e-5, q.shape)
    joints = JointSamples(t_ns=np.round(t * 1e9).astype(np.int64), names=NAMES, position=q,
                          velocity=None, effort=q.copy())
    return Recording(joints=joints, imu=None)


def test_each_limb_gets_its_own_band() -> None:
    sig = condition(_recording(), joint_groups=[("A1", "A2"), ("B1", "B2")])
    a1, a2, b1, b2 = (sig.joint_filter(c) for c in range(4))
    assert a1 == a2 and b1 == b2
    assert a1.cutoff_hz(RATE) < 0.5 * b1.cutoff_hz(RATE)
    # The widest filter is limb B's, as one filter for every joint would be.
    one = condition(_recording())
    assert sig.settings == b1 == one.settings and not one.joint_settings
    # q̈ of the slow limb is less noisy with its own longer window.
    def ddq_error(s: object) -> float:
        t, ddq = s.t_s, s.ddq[:, 0]  # type: ignore[attr-defined]
        truth = -0.5 * (2 * np.pi * 0.8) ** 2 * np.sin(2 * np.pi * 0.8 * t)
        return float(np.sqrt(np.mean((ddq - truth) ** 2)))

    own, shared = ddq_error(sig), ddq_error(one)
    assert own < 0.5 * shared


def test_cutoffs_by_hand() -> None:
    sig = condition(_recording(), joint_groups=[("A1", "A2"), ("B1", "B2")],
                    cutoffs={"A2": 5.0})
    assert sig.joint_filter(0) == sig.joint_filter(1)
    assert sig.joint_filter(0).cutoff_hz(RATE) == pytest.approx(5.0, rel=0.1)
    every = condition(_recording(), cutoffs={"joints": 3.0})
    assert every.settings.cutoff_hz(RATE) == pytest.approx(3.0, rel=0.1)


def test_cutoffs_from_the_topics_file_and_the_command_line(tmp_path: Path) -> None:
    toml = tmp_path / "topics.toml"
    toml.write_text('[topics]\nimu = "/imu"\n[filter]\ncutoff_hz = { joints = 4.0, imu = 2 }\n')
    options = AnalysisOptions(topics_file=str(toml), filter_cutoff_hz={"imu": 1.5})
    assert filter_cutoffs(options) == {"joints": 4.0, "imu": 1.5}
    toml.write_text("[filter]\ncutoff_hz = 6\n")
    assert filter_cutoffs(AnalysisOptions(topics_file=str(toml))) == {"joints": 6.0}
    toml.write_text('[filter]\ncutoff_hz = "fast"\n')
    with pytest.raises(OptionError) as err:
        filter_cutoffs(AnalysisOptions(topics_file=str(toml)))
    assert err.value.option == "topics_file"
    args = build_parser().parse_args(["log.mcap", "--cutoff", "joints=4,FL_hip=9"])
    assert options_from_args(args).filter_cutoff_hz == {"joints": 4.0, "FL_hip": 9.0}
    args = build_parser().parse_args(["log.mcap", "--cutoff", "4"])
    assert options_from_args(args).filter_cutoff_hz == {"joints": 4.0}
    with pytest.raises(UsageError):
        options_from_args(build_parser().parse_args(["log.mcap", "--cutoff", "joints=x"]))
    with pytest.raises(OptionError):
        AnalysisOptions(filter_cutoff_hz={"joints": -1.0}).validate()
