"""The robot in the ``.rrd``: URDF geometry, a kinematic skeleton, and the recorded motion.

Rerun's URDF loader (``rerun.urdf.UrdfTree``) logs the links' visuals under
``robot/<robot name>/...`` (collisions are dropped: the view draws the visuals). We animate
every joint the log measured with whole ``parent_from_child`` transforms (translation, rotation
``q(origin rpy) ⊗ q(axis, angle)``, parent and child frame) per kept sample, one
``send_columns`` per joint and span (prismatic joints use the loader's own transforms), and the
body with the log's world_from_base poses when it has them. Missing meshes (``package://``
paths, e.g. Unitree's) are removed before loading, and a skeleton of line segments (parent
link origin -> joint origin) keeps the motion visible for links without geometry.
:func:`load_robot` logs what does not move once; :func:`animate_robot` the motion of a whole
log or of one block of a streamed one.
"""

from __future__ import annotations

import os
import stat
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.urdf as rru

from legid.diagnostics import paths
from legid.diagnostics.chunks import merge_static
from legid.diagnostics.decimation import ANIMATION_RATE_HZ, Display
from legid.diagnostics.style import SKELETON_COLOR, rgb
from legid.mesh_paths import resolve_mesh, search_paths_from_environment
from legid.recording import Recording

_MOVABLE = ("revolute", "continuous", "prismatic")
SKELETON_RADIUS_M = 0.008


@dataclass(frozen=True)
class RobotView:
    """Where the 3D view looks: its frame, and a camera that shows the whole robot.

    Attributes:
        frame: the frame the view is drawn in (the log's world, else the root link).
        target: (3,) point looked at, in ``frame`` [m].
        eye: (3,) camera position, in ``frame`` [m].
    """

    frame: str
    target: tuple[float, float, float]
    eye: tuple[float, float, float]


def robot_reach(tree: rru.UrdfTree) -> float:
    """Longest chain from the root, summed over its joint offsets [m] (≥ 0.1): an upper bound
    of the robot's size, for the camera distance."""
    children: dict[str, list[rru.UrdfJoint]] = {}
    for joint in tree.joints():
        children.setdefault(joint.parent_link, []).append(joint)

    def reach(link: str, depth: int) -> float:
        if depth > 200:  # a deeper tree is not drawn sensibly anyway
            return 0.0
        return max((float(np.linalg.norm(j.origin_xyz)) + reach(j.child_link, depth + 1)
                    for j in children.get(link, [])), default=0.0)

    return max(reach(tree.root_link().name, 0), 0.1)


def camera(recording: Recording, frame: str, reach_m: float) -> RobotView:
    """A view from the front-left, above, far enough for the whole robot (its reach around the
    body's first pose; the root's origin without one)."""
    pose = recording.base_pose
    centre = (np.asarray(pose.translation, dtype=np.float64)[0]
              if pose is not None and len(pose.translation) else np.zeros(3))
    target = centre + np.array([0.0, 0.0, -0.3 * reach_m])
    eye = target + reach_m * np.array([1.3, 1.6, 0.9])
    return RobotView(frame, (float(target[0]), float(target[1]), float(target[2])),
                     (float(eye[0]), float(eye[1]), float(eye[2])))


def robot_frame(recording: Recording, root_link: str) -> str:
    """The frame the 3D view is drawn in: the log's world when it has the body's pose."""
    if recording.base_pose is not None:
        return recording.base_pose.parent_frame or "world"
    return root_link


#: Largest mesh file copied into the ``.rrd`` [bytes], and the largest total.
MAX_MESH_BYTES = 64 * 2**20
MAX_MESHES_BYTES = 256 * 2**20


def sanitize_urdf(
    text: str,
    urdf_dir: Path | None,
    search_paths: Sequence[Path] = (),
    copy_to: Path | None = None,
) -> str:
    """URDF text that Rerun's loader accepts and that reads no file the user did not allow:
    every mesh is resolved by :func:`legid.mesh_paths.resolve_mesh` (allowed roots, mesh types,
    regular files only) and copied into ``copy_to`` (its ``filename`` then names the copy);
    a visual whose mesh does not resolve is dropped, textures are dropped, only the first
    ``<material>`` of a visual is kept, and collisions are dropped (the 3D view draws the
    visuals; a collision mesh would be a second copy of its bytes).

    Args:
        text: URDF XML.
        urdf_dir: folder of the URDF file the user gave (its package resolves meshes); None
            for a URDF taken from a log (only ``search_paths`` then).
        search_paths: folders the user named for meshes.
        copy_to: folder for the mesh copies (None: every mesh is dropped).
    Raises:
        ET.ParseError: the text is not XML.
    """
    root = ET.fromstring(text)
    copied: dict[Path, str] = {}
    budget = [MAX_MESHES_BYTES]
    for link in root.iter("link"):
        for element in list(link.findall("collision")):
            link.remove(element)  # the viewer draws the visuals: collisions only cost bytes
        for kind in ("visual",):
            for element in list(link.findall(kind)):
                mesh = element.find("geometry/mesh")
                if mesh is not None:
                    local = _copy_mesh(mesh.get("filename", ""), urdf_dir, search_paths,
                                       copy_to, copied, budget)
                    if local is None:
                        link.remove(element)
                        continue
                    mesh.set("filename", local)
                for extra in element.findall("material")[1:]:
                    element.remove(extra)
    for material in root.iter("material"):
        for texture in list(material.findall("texture")):
            material.remove(texture)
    return ET.tostring(root, encoding="unicode")


def _copy_mesh(
    uri: str,
    urdf_dir: Path | None,
    search_paths: Sequence[Path],
    copy_to: Path | None,
    copied: dict[Path, str],
    budget: list[int],
) -> str | None:
    """The path of a private copy of an allowed mesh, or None."""
    if copy_to is None:
        return None
    found = resolve_mesh(uri, urdf_dir, search_paths)
    if found is None:
        return None
    if found in copied:
        return copied[found]
    data = read_mesh(found, max_bytes=min(MAX_MESH_BYTES, budget[0]))
    if data is None:
        return None
    budget[0] -= len(data)
    local = copy_to / f"mesh{len(copied)}{found.suffix.lower()}"
    local.write_bytes(data)
    copied[found] = str(local)
    return str(local)


def read_mesh(path: Path, *, max_bytes: int) -> bytes | None:
    """The bytes of a mesh :func:`legid.mesh_paths.resolve_mesh` returned, read without
    following a link swapped in since, refusing anything but a regular file of at most
    ``max_bytes`` (the check and the read are one open file)."""
    flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0)
    try:
        fd = os.open(path, flags)
    except OSError:
        return None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode) or info.st_size > max_bytes:
            return None
        with os.fdopen(fd, "rb", closefd=False) as handle:
            data = handle.read(max_bytes + 1)
        return data if len(data) <= max_bytes else None
    except OSError:
        return None
    finally:
        os.close(fd)


@dataclass(frozen=True)
class RobotScene:
    """The robot as logged: its kinematic tree, the view's frame and camera, and the joints
    the animation moves.

    Attributes:
        tree: Rerun's URDF tree (joints, links).
        view: the 3D view's frame and camera.
        root: the root link.
        animated: the movable joints the log has positions of.
    """

    tree: rru.UrdfTree
    view: RobotView
    root: str
    animated: tuple[str, ...]


def load_robot(
    rec: rr.RecordingStream,
    recording: Recording,
    urdf_path: str | None,
    mesh_paths: Sequence[str | Path] = (),
) -> tuple[RobotScene | None, list[str]]:
    """Log the robot's geometry, a skeleton where links have none, and every joint that does
    not move (fixed, or without data) at rest.

    Args:
        rec: the stream.
        recording: the log (its first block for a streamed log: URDF text, joint names, the
            body's first pose for the camera).
        urdf_path: the ``--urdf`` file when given (its package resolves meshes), else the
            log's own description is used (its meshes only from ``mesh_paths``).
        mesh_paths: folders the user allowed meshes to be read from (then ROS's
            ``ROS_PACKAGE_PATH`` and ``AMENT_PREFIX_PATH``).
    Returns:
        (the scene, or None without a usable URDF; warnings).
    """
    text = Path(urdf_path).read_text() if urdf_path else recording.urdf
    if text is None:
        return None, ["no robot description: the 3D view is empty"]
    urdf_dir = Path(urdf_path).resolve().parent if urdf_path else None
    with tempfile.TemporaryDirectory(prefix="legid-urdf-") as folder:
        try:
            search = [Path(p) for p in mesh_paths] + search_paths_from_environment()
            clean = sanitize_urdf(text, urdf_dir, search, Path(folder))
        except ET.ParseError as err:
            return None, [f"the robot description is not XML ({err}): the 3D view is empty"]
        path = Path(folder) / "robot.urdf"
        path.write_text(clean)
        try:
            tree = rru.UrdfTree.from_file_path(path, entity_path_prefix=paths.ROBOT)
            # Geometry only: every joint's transform is ours (the loader's /tf_static frames
            # would shadow the animated ones, and the robot would not move in the viewer).
            rec.send_chunks(merge_static(tree.stream(include_joint_transforms=False).to_chunks()))
        except RuntimeError as err:  # Rerun's URDF parser: unsupported tags, bad geometry
            return None, [f"Rerun cannot load the URDF ({err}): the 3D view is empty"]
    drawn = {link.get("name") for link in ET.fromstring(clean).iter("link")
             if link.find("visual") is not None}
    root = tree.root_link().name
    frame = robot_frame(recording, root)
    rec.log(paths.ROBOT, rr.CoordinateFrame(frame), static=True)
    _log_skeleton(rec, tree, drawn)
    animated, missing = [], []
    for joint in tree.joints():
        if joint.joint_type in _MOVABLE and joint.name in recording.joints.names:
            animated.append(joint.name)
            continue
        if joint.joint_type in _MOVABLE:
            missing.append(joint.name)
        rec.log(paths.joint_transform(joint.name), joint.compute_transform(0.0, clamp=False),
                static=True)
    warnings = ([f"joints without data stay at rest in the 3D view: {', '.join(missing)}"]
                if missing else [])
    scene = RobotScene(tree, camera(recording, frame, robot_reach(tree)), root, tuple(animated))
    return scene, warnings


Window = tuple[int | None, int | None]


def animate_robot(rec: rr.RecordingStream, scene: RobotScene, recording: Recording,
                  display: Display, window: Window = (None, None)) -> None:
    """The recorded motion of the messages stamped in ``window`` ([start, stop) [ns], None:
    unbounded): every animated joint's whole transform and the body's pose, at the samples
    ``display`` keeps at :data:`ANIMATION_RATE_HZ`."""
    _animate_joints(rec, scene, recording, display, window)
    _animate_body(rec, scene, recording, display, window)


def _seconds(display: Display, t_ns: np.ndarray) -> np.ndarray:
    return np.asarray((np.asarray(t_ns) - display.t0_ns) * 1e-9, dtype=np.float64)


def log_robot(
    rec: rr.RecordingStream,
    recording: Recording,
    urdf_path: str | None,
    mesh_paths: Sequence[str | Path] = (),
    full_rate: bool = False,
) -> tuple[RobotView | None, list[str]]:
    """:func:`load_robot` then :func:`animate_robot` over the whole ``recording``; returns the
    3D view's frame and camera (None without a usable URDF) and the warnings."""
    scene, warnings = load_robot(rec, recording, urdf_path, mesh_paths)
    if scene is None:
        return None, warnings
    animate_robot(rec, scene, recording, Display(int(recording.joints.t_ns[0]), full_rate))
    return scene.view, warnings


def _log_skeleton(rec: rr.RecordingStream, tree: rru.UrdfTree, drawn: set[str | None]) -> None:
    """A segment (parent link origin -> joint origin) for every joint whose child link has no
    visual: the motion stays visible without meshes, and costs nothing where they exist."""
    for joint in tree.joints():
        if joint.child_link in drawn:
            continue
        rec.log(
            paths.skeleton(joint.name),
            rr.LineStrips3D([[(0.0, 0.0, 0.0), tuple(joint.origin_xyz)]],
                            radii=SKELETON_RADIUS_M, colors=rgb(SKELETON_COLOR)),
            rr.CoordinateFrame(joint.parent_link),
            static=True,
        )


def _quaternion_product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of (..., 4) xyzw quaternions."""
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ], axis=-1)


def _rpy_quaternion(rpy: tuple[float, float, float]) -> np.ndarray:
    """(4,) xyzw quaternion of URDF roll-pitch-yaw (R = Rz(yaw) Ry(pitch) Rx(roll))."""
    r, p, y = (0.5 * np.asarray(rpy, dtype=np.float64))
    qx = np.array([np.sin(r), 0.0, 0.0, np.cos(r)])
    qy = np.array([0.0, np.sin(p), 0.0, np.cos(p)])
    qz = np.array([0.0, 0.0, np.sin(y), np.cos(y)])
    return _quaternion_product(_quaternion_product(qz, qy), qx)


def revolute_quaternions(
    origin_rpy: tuple[float, float, float], axis: tuple[float, float, float], angle: np.ndarray
) -> np.ndarray:
    """(N, 4) xyzw rotation parent_from_child of a revolute joint at (N,) angles [rad]."""
    u = np.asarray(axis, dtype=np.float64)
    u = u / np.linalg.norm(u)
    half = 0.5 * np.asarray(angle, dtype=np.float64)[:, None]
    about_axis = np.concatenate([np.sin(half) * u, np.cos(half)], axis=1)
    return _quaternion_product(_rpy_quaternion(origin_rpy), about_axis)


def _animate_joints(rec: rr.RecordingStream, scene: RobotScene, recording: Recording,
                    display: Display, window: Window) -> None:
    """Every animated joint's parent_from_child transform on its own entity, whole per kept
    sample."""
    joints = recording.joints
    rows = display.rows(joints.t_ns, window=window, rate_hz=ANIMATION_RATE_HZ)
    if rows.shape[0] == 0:
        return
    index = [rr.TimeColumn("time", duration=_seconds(display, joints.t_ns[rows]))]
    for joint in scene.tree.joints():
        if joint.name not in scene.animated:
            continue
        entity = paths.joint_transform(joint.name)
        values = np.asarray(joints.position)[rows, joints.names.index(joint.name)]
        if joint.joint_type == "prismatic":
            columns = joint.compute_transform_columns(values.tolist(), clamp=False)
            rec.send_columns(entity, indexes=index, columns=columns)
            continue
        # Whole transforms per sample: a static translation or frame pair beside temporal
        # rotations leaves the joint at rest in the viewer (seen in the web viewer 0.41).
        n = values.shape[0]
        rec.send_columns(entity, indexes=index, columns=rr.Transform3D.columns(
            translation=np.tile(np.asarray(joint.origin_xyz, dtype=np.float64), (n, 1)),
            quaternion=revolute_quaternions(joint.origin_rpy, joint.axis, values),
            parent_frame=[joint.parent_link] * n, child_frame=[joint.child_link] * n))


def _animate_body(rec: rr.RecordingStream, scene: RobotScene, recording: Recording,
                  display: Display, window: Window) -> None:
    pose = recording.base_pose
    frame = scene.view.frame
    if pose is None or frame == scene.root:
        return
    rows = display.rows(pose.t_ns, window=window, rate_hz=ANIMATION_RATE_HZ)
    n = rows.shape[0]
    if n == 0:
        return
    rec.send_columns(
        paths.base_pose(),
        indexes=[rr.TimeColumn("time", duration=_seconds(display, pose.t_ns[rows]))],
        columns=rr.Transform3D.columns(
            translation=np.asarray(pose.translation, dtype=np.float64)[rows],
            quaternion=np.asarray(pose.rotation_xyzw, dtype=np.float64)[rows],
            parent_frame=[frame] * n,
            child_frame=[scene.root] * n,
        ),
    )
