"""Resolve a URDF's mesh references the way ROS tools do, inside allowed folders only.

Pure functions (no pybullet, no numpy): the recorder uses them to load collision meshes, the
analyzer's diagnostics to embed visual meshes. A URDF is untrusted input, so a reference resolves
only to a regular file with a mesh suffix (:data:`MESH_SUFFIXES`) inside an allowed root:

- the URDF's own folder and its package (the nearest ancestor, at most
  :data:`PACKAGE_SEARCH_DEPTH` levels up, named as the ``package://`` package or holding a
  ``package.xml``), when the URDF is a file the user named;
- the search paths the caller passes (``--mesh-path``, :func:`search_paths_from_environment`).

Forms understood: ``package://PKG/REST`` (``PKG`` found as ``ROOT/PKG``, ``ROOT/share/PKG``
(ament and the example-robot-data layout) or ``ROOT`` itself when named ``PKG``), ``file://``
URLs and absolute paths (kept only inside an allowed root), and paths relative to the URDF's
folder. Symbolic links are followed before the root check, so a link cannot lead outside.
"""

from __future__ import annotations

import os
import stat
from collections.abc import Mapping, Sequence
from pathlib import Path
from urllib.parse import unquote

__all__ = [
    "MESH_SUFFIXES",
    "PACKAGE_SEARCH_DEPTH",
    "allowed_roots",
    "resolve_mesh",
    "search_paths_from_environment",
]

#: Mesh file types a loader may read (lower case).
MESH_SUFFIXES = frozenset({".stl", ".dae", ".obj", ".ply", ".glb", ".gltf", ".3ds", ".fbx"})
#: How many folders above the URDF's own one may be its package root.
PACKAGE_SEARCH_DEPTH = 3
_PACKAGE = "package://"
_FILE = "file://"


def search_paths_from_environment(environ: Mapping[str, str] | None = None) -> list[Path]:
    """Search roots ROS sets up: ``ROS_PACKAGE_PATH`` entries (ROS 1) and ``share`` below each
    ``AMENT_PREFIX_PATH`` entry (ROS 2), in that order; empty entries are skipped."""
    env = os.environ if environ is None else environ
    roots = [Path(p) for p in env.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
    roots += [Path(p) / "share" for p in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return roots


def allowed_roots(
    uri: str, urdf_dir: Path | None, search_paths: Sequence[Path]
) -> list[Path]:
    """The folders ``uri`` may resolve into (existing ones, symbolic links followed)."""
    roots: list[Path] = []
    if urdf_dir is not None:
        roots.append(urdf_dir)
        roots.extend(_package_roots(urdf_dir, _package_name(uri)))
    roots.extend(search_paths)
    out: list[Path] = []
    for root in roots:
        try:
            real = root.resolve(strict=True)
        except (OSError, RuntimeError):
            continue
        if real.is_dir() and real not in out and real != Path(real.anchor):
            out.append(real)
    return out


def resolve_mesh(uri: str, urdf_dir: Path | None, search_paths: Sequence[Path]) -> Path | None:
    """The mesh file ``uri`` names, or None when it is not found inside an allowed root.

    Args:
        uri: the ``filename`` attribute of a URDF ``<mesh>``.
        urdf_dir: folder of the URDF file the user named (None: a URDF from a log, which may
            only use ``search_paths``).
        search_paths: extra roots in priority order (e.g. ``--mesh-path``, then
            :func:`search_paths_from_environment`).

    Returns:
        The resolved absolute path of a regular file with a suffix in :data:`MESH_SUFFIXES`.
    """
    roots = allowed_roots(uri, urdf_dir, search_paths)
    for candidate in _candidates(uri.strip(), urdf_dir, search_paths):
        found = _checked(candidate, roots)
        if found is not None:
            return found
    return None


def _package_name(uri: str) -> str | None:
    if not uri.startswith(_PACKAGE):
        return None
    name = uri[len(_PACKAGE):].split("/", 1)[0]
    return name or None


def _package_roots(urdf_dir: Path, package: str | None) -> list[Path]:
    """Ancestors of ``urdf_dir`` (at most PACKAGE_SEARCH_DEPTH up) that are a package root."""
    out = []
    for level, folder in enumerate([urdf_dir, *urdf_dir.parents]):
        if level > PACKAGE_SEARCH_DEPTH or folder == Path(folder.anchor):
            break
        if (package is not None and folder.name == package) or (folder / "package.xml").is_file():
            out.append(folder)
    return out


def _candidates(uri: str, urdf_dir: Path | None, search_paths: Sequence[Path]) -> list[Path]:
    if uri.startswith(_PACKAGE):
        package, _, rest = uri[len(_PACKAGE):].partition("/")
        if not package or not rest:
            return []
        bases = [] if urdf_dir is None else _package_roots(urdf_dir, package)
        bases = [b for b in bases if b.name == package]
        for root in search_paths:
            bases += [root / package, root / "share" / package]
            if root.name == package:
                bases.append(root)
        return [base / rest for base in bases]
    if uri.startswith(_FILE):
        uri = unquote(uri[len(_FILE):])
    path = Path(uri)
    if path.is_absolute():
        return [path]
    if not uri:
        return []
    bases = ([] if urdf_dir is None else [urdf_dir]) + list(search_paths)
    return [base / path for base in bases]


def _checked(candidate: Path, roots: Sequence[Path]) -> Path | None:
    try:
        real = candidate.resolve(strict=True)
        mode = real.stat().st_mode
    except (OSError, RuntimeError):
        return None
    if not stat.S_ISREG(mode) or real.suffix.lower() not in MESH_SUFFIXES:
        return None
    if not any(real.is_relative_to(root) for root in roots):
        return None
    return real
