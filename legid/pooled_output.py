"""What a pooled identification (``legid.pooled``) adds to the JSON document and the terminal:
the list of its sources, and each log's held-out errors under the pooled estimates."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from legid.analysis import Analysis
from legid.json_output import to_document
from legid.pooled import PooledAnalysis


def _floats(values: Any) -> list[float] | None:
    return None if values is None else [float(v) for v in values]


def source_document(log: Analysis) -> dict[str, Any]:
    """One source of a pooled document: the log, its samples and filters, and per limb and
    method its held-out torque RMS errors [N·m] under the pooled estimates."""
    setup = log.setup
    meta = setup.log.metadata
    holdout: dict[str, Any] = {}
    for name, limb in log.limbs.items():
        holdout[name] = {
            "torque_rms_holdout": _floats(limb.torque_rms),
            "holdout_rms": {m: _floats(o.holdout_rms) for m, o in limb.methods.items()},
        }
    return {
        "source": Path(log.source).name,
        "path": log.source,
        "robot": meta.get("robot"), "scenario": meta.get("scenario"),
        "sensor_profile": meta.get("sensor_profile"), "seed": meta.get("seed"),
        "n_samples": int(setup.n_samples),
        "n_identification": int(setup.n_identification),
        "duration_s": float(setup.duration_s),
        "streamed_blocks_of": setup.block_samples,
        "encoder_step_rad": setup.encoder_step,
        "filters": {
            "joints": setup.settings.to_dict(),
            "imu": None if setup.imu_settings is None else setup.imu_settings.to_dict(),
        },
        "holdout": holdout,
        "warnings": list(log.warnings),
    }


def pooled_document(pooled: PooledAnalysis) -> dict[str, Any]:
    """The JSON document of a pooled identification: the one-log layout for the pooled
    estimates (``signals`` counts every log; ``filters`` is the first log's), plus
    ``sources``, one entry per log (``docs/json-output.md``)."""
    document = to_document(pooled.analysis)
    document["source"] = " + ".join(Path(s).name for s in pooled.sources)
    document["sources"] = [source_document(log) for log in pooled.logs]
    return document


def format_sources(pooled: PooledAnalysis) -> str:
    """Terminal lines: each log's samples and its worst held-out error per method (% of the
    joint's torque RMS) under the pooled estimates."""
    lines = [f"pooled from {len(pooled.logs)} logs:"]
    for log in pooled.logs:
        setup = log.setup
        cells = []
        for name, limb in log.limbs.items():
            if limb.torque_rms is None:
                continue
            for m, outcome in limb.methods.items():
                if outcome.holdout_rms is None:
                    continue
                worst = max((e / r for e, r in zip(outcome.holdout_rms, limb.torque_rms,
                                                   strict=True) if r > 0), default=0.0)
                cells.append(f"{name} {m} {100 * worst:.1f}%")
        held = f"; held-out worst joint: {', '.join(cells)}" if cells else ""
        lines.append(f"  {Path(log.source).name}: {setup.n_samples} samples "
                     f"({setup.duration_s:.1f} s), filter {setup.settings.describe()}{held}")
    return "\n".join(lines)


__all__ = ["format_sources", "pooled_document", "source_document"]
