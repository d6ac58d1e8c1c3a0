"""Reading an .rrd back in tests: its chunks per entity, a component's values, scalar series."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
from rerun.chunk import RrdReader

Chunks = dict[str, list[pa.RecordBatch]]


def read_chunks(rrd: Path) -> Chunks:
    """Entity path (no leading slash) -> record batches of its chunks, in file order."""
    out: Chunks = {}
    for chunk in RrdReader(rrd).stream().collect().stream():
        out.setdefault(chunk.entity_path.lstrip("/"), []).append(chunk.to_record_batch())
    return out


def column(chunks: Chunks, entity: str, name: str) -> list[object]:
    """Every value of component column ``name`` of ``entity``."""
    values: list[object] = []
    for batch in chunks[entity]:
        if name in batch.schema.names:
            values += batch.column(name).to_pylist()
    return values


def scalars(chunks: Chunks, entity: str) -> np.ndarray:
    """(rows, series) of a time series entity."""
    return np.asarray(column(chunks, entity, "Scalars:scalars"), dtype=np.float64)
