"""Which topic holds what: the log contract's defaults, every one remappable."""

from __future__ import annotations

import os
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, fields, replace
from typing import Any

from legid import schema
from legid.errors import OptionError, UsageError
from legid.text_input import read_text_file

__all__ = ["TopicMap"]


@dataclass(frozen=True)
class TopicMap:
    """Topic names of a log (defaults from :mod:`legid.schema`).

    Attributes:
        joints: JointState topics, merged by joint name (one or several; none for an IMU-only
            log, whose Recording then has zero joints).
        imu: the IMU topic (``sensor_msgs/msg/Imu``).
        robot_description: URDF topic (``std_msgs/msg/String``).
        contacts_prefix: ``WrenchStamped`` topics ``<prefix><foot>`` are contact wrenches.
        commanded: commanded torques (JointState effort).
        tf: world_from_base poses (``tf2_msgs/msg/TFMessage``).
    """

    joints: tuple[str, ...] = (schema.JOINT_STATES_TOPIC,)
    imu: str = schema.IMU_TOPIC
    robot_description: str = schema.ROBOT_DESCRIPTION_TOPIC
    contacts_prefix: str = schema.CONTACT_TOPIC_PREFIX
    commanded: str = schema.COMMANDED_TORQUE_TOPIC
    tf: str = schema.TF_TOPIC

    def required(self) -> tuple[str, ...]:
        """Topics that must exist: the joint topics and any topic remapped from its default."""
        default = TopicMap()
        extra = tuple(
            getattr(self, f.name)
            for f in fields(self)
            if f.name not in ("joints", "contacts_prefix")
            and getattr(self, f.name) != getattr(default, f.name)
        )
        return self.joints + extra

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any], *, origin: str = "topic map") -> TopicMap:
        """Build from ``{"imu": "/my/imu", "joints": ["/a", "/b"], ...}`` (unknown keys refused)."""
        known = {f.name for f in fields(cls)}
        changes: dict[str, Any] = {}
        for key, value in mapping.items():
            if key not in known:
                raise UsageError(
                    f"{origin}: unknown topic key {key!r}; expected one of {sorted(known)}"
                )
            if key == "joints":
                items = [value] if isinstance(value, str) else list(value)
                if not all(isinstance(v, str) and v for v in items):
                    raise UsageError(f"{origin}: 'joints' must be a topic or a list of topics")
                changes[key] = tuple(items)
            elif isinstance(value, str) and value:
                changes[key] = value
            else:
                raise UsageError(f"{origin}: {key!r} must be a non-empty topic name, got {value!r}")
        return replace(cls(), **changes)

    @classmethod
    def from_pairs(cls, pairs: Iterable[str]) -> TopicMap:
        """Build from ``["imu=/my/imu", "joints=/a,/b"]`` (the ``--topic`` option)."""
        mapping: dict[str, Any] = {}
        for pair in pairs:
            key, sep, value = pair.partition("=")
            if not sep or not key.strip() or not value.strip():
                raise UsageError(f"topic remap {pair!r}: expected KEY=/topic, e.g. imu=/my/imu")
            key, value = key.strip(), value.strip()
            mapping[key] = [v.strip() for v in value.split(",")] if key == "joints" else value
        return cls.from_mapping(mapping, origin="`topics`")

    @classmethod
    def from_file(cls, path: str | os.PathLike[str]) -> TopicMap:
        """Build from a TOML file: top-level keys, or a ``[topics]`` table.

        Raises:
            OptionError: (option ``topics_file``) not a readable UTF-8 text file, not TOML.
            UsageError: unknown keys or values that are not topic names.
        """
        text = read_text_file(path, option="topics_file", what="a TOML file of topic names")
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as err:
            raise OptionError(
                f"topic map {path} is not valid TOML: {err}", option="topics_file",
                value=str(path),
            ) from err
        table = data.get("topics", data)
        if not isinstance(table, dict):
            raise OptionError(f"topic map {path}: [topics] must be a table",
                              option="topics_file", value=str(path))
        return cls.from_mapping(table, origin=str(path))
