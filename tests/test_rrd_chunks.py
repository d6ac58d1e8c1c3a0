"""One chunk per static entity: the URDF loader's one-row static chunks merged keep every
component and value of every entity."""

from __future__ import annotations

from pathlib import Path

import pybullet_data
import pytest
import rerun.chunk as rc
import rerun.urdf as rru

from legid.diagnostics.chunks import merge_static

URDFS = [Path(pybullet_data.getDataPath()) / "cartpole.urdf",
         Path(pybullet_data.getDataPath()) / "TwoJointRobot_w_fixedJoints.urdf"]


def _contents(chunks: list[rc.Chunk]) -> dict[tuple[str, bool, str], list[object]]:
    out: dict[tuple[str, bool, str], list[object]] = {}
    for chunk in chunks:
        batch = chunk.to_record_batch()
        for field, column in zip(batch.schema, batch.columns, strict=True):
            if (field.metadata or {}).get(b"rerun:kind") == b"data":
                out.setdefault((chunk.entity_path, chunk.is_static, field.name), []).extend(
                    column.to_pylist())
    return out


@pytest.mark.parametrize("urdf", URDFS, ids=lambda p: p.name)
def test_merged_chunks_hold_the_loaders_content(urdf: Path) -> None:
    chunks = rru.UrdfTree.from_file_path(urdf, entity_path_prefix="robot").stream(
        include_joint_transforms=False).to_chunks()
    merged = merge_static(chunks)
    static_entities = {c.entity_path for c in chunks if c.is_static}
    assert len(merged) < len(chunks)  # the loader sends several chunks per visual
    assert sorted(c.entity_path for c in merged if c.is_static) == sorted(static_entities)
    assert _contents(merged) == _contents(chunks)
