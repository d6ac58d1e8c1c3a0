"""Where the robot descriptions of installed packages live (for tests on more than one robot)."""

from __future__ import annotations

import sysconfig
import xml.etree.ElementTree as ET
from importlib import metadata
from pathlib import Path

import pybullet_data
import pytest


def example_robot_data(relative: str) -> Path:
    """A file below example-robot-data's ``robots`` folder (the pip package puts it under
    ``site-packages/cmeel.prefix/share/example-robot-data/robots``); skips when absent."""
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        pytest.skip("example-robot-data is not installed (pip install example-robot-data)")
    path = Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots"))) / relative
    if not path.exists():
        pytest.skip(f"{path} not found in the example-robot-data install")
    return path


def robot_file(path: Path) -> Path:
    """``path`` if it exists, else skip the test (the package or checkout is missing)."""
    if not path.is_file():
        pytest.skip(f"{path} is not installed")
    return path


EXAMPLE_ROBOTS = (
    Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix/share/example-robot-data/robots"
)
PYBULLET_DATA = Path(pybullet_data.getDataPath())
UNITREE = Path(__file__).resolve().parents[1] / ".." / "shared" / "external" / "unitree-urdfs"

HYQ = EXAMPLE_ROBOTS / "hyq_description/robots/hyq_no_sensors.urdf"
ANYMAL_B = EXAMPLE_ROBOTS / "anymal_b_simple_description/robots/anymal.urdf"
ANYMAL_C = EXAMPLE_ROBOTS / "anymal_c_simple_description/urdf/anymal.urdf"
SOLO12 = EXAMPLE_ROBOTS / "solo_description/robots/solo12.urdf"
A1 = PYBULLET_DATA / "a1/a1.urdf"
LAIKAGO = PYBULLET_DATA / "laikago/laikago_toes_zup.urdf"
MINI_CHEETAH = PYBULLET_DATA / "mini_cheetah/mini_cheetah.urdf"
GO1 = UNITREE / "go1.urdf"
GO2 = UNITREE / "go2_description.urdf"
ALIENGO = UNITREE / "aliengo.urdf"


def shared_names(text: str) -> tuple[str, dict[str, str]]:
    """The URDF with every movable joint's child link renamed to the joint's name and every
    fixed joint renamed to its child link's name; and the map old link name -> new."""
    root = ET.fromstring(text)
    joints = root.findall("joint")
    renamed = {j.find("child").get("link", ""): j.get("name", "")  # type: ignore[union-attr]
               for j in joints if j.get("type") in ("revolute", "continuous", "prismatic")}
    for link in root.findall("link"):
        link.set("name", renamed.get(link.get("name", ""), link.get("name", "")))
    for joint in joints:
        for tag in ("parent", "child"):
            element = joint.find(tag)
            assert element is not None
            element.set("link", renamed.get(element.get("link", ""), element.get("link", "")))
        if joint.get("type") == "fixed":
            joint.set("name", joint.find("child").get("link", ""))  # type: ignore[union-attr]
    return ET.tostring(root, encoding="unicode"), renamed
