"""Fewer chunks for the same content: every chunk of a ``.rrd`` carries its own Arrow schema
(1.5–3 kB, whatever it holds), so one-row static chunks of one entity are worth merging.

Rerun's URDF loader sends each visual as three one-row static chunks (its geometry, its instance
pose, its coordinate frame): 51 of the 4 s log's 350 recording chunks. Merged, each visual is one
chunk holding the same components; what the viewer shows does not change (static data has no
time, and the components are distinct).
"""

from __future__ import annotations

from collections.abc import Iterable

import pyarrow as pa
import rerun.chunk as rc

_SKIPPED_KINDS = (b"control", b"index")


def merge_static(chunks: Iterable[rc.Chunk]) -> list[rc.Chunk]:
    """``chunks`` with every entity's one-row static chunks merged into one (when their
    components are distinct); every other chunk as it was, in order."""
    out: list[rc.Chunk] = []
    groups: dict[str, list[rc.Chunk]] = {}
    for chunk in chunks:
        if chunk.is_static and chunk.num_rows == 1:
            groups.setdefault(chunk.entity_path, []).append(chunk)
        else:
            out.append(chunk)
    for entity, group in groups.items():
        out += _merged(entity, group) if len(group) > 1 else group
    return out


def _merged(entity: str, group: list[rc.Chunk]) -> list[rc.Chunk]:
    fields: list[pa.Field] = []
    arrays: list[pa.Array] = []
    for chunk in group:
        batch = chunk.to_record_batch()
        for field, array in zip(batch.schema, batch.columns, strict=True):
            if (field.metadata or {}).get(b"rerun:kind") in _SKIPPED_KINDS:
                continue
            fields.append(field)
            arrays.append(array)
    if len({f.name for f in fields}) != len(fields):  # a component twice: keep the chunks
        return group
    schema = pa.schema(fields, metadata={b"rerun:entity_path": entity.encode()})
    return rc.Chunk.from_record_batch(pa.RecordBatch.from_arrays(arrays, schema=schema),
                                      index=None)


__all__ = ["merge_static"]
