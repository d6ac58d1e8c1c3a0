"""Where a URDF's mesh files may be read from: allowed roots only (a URDF can be untrusted).

A mesh reference (``package://NAME/rest``, ``file:///abs``, an absolute or a relative path)
resolves to a file only inside an *allowed root*:

- the URDF's own package when the URDF is a file the user gave (``urdf_dir``): the nearest
  ancestor of its folder named ``NAME`` for ``package://NAME/...``; for relative paths and
  ``file://`` URLs, the package folder (the nearest ancestor with a ``package.xml``, else the
  parent of a folder named ``urdf``, else the URDF's folder);
- every explicit search path (``S/NAME/rest`` or, when ``S`` is itself named ``NAME``,
  ``S/rest``; relative and absolute paths inside ``S``).

The file must be a regular file (no device, FIFO or socket) whose real path (symbolic links
followed) stays in the root, with a mesh suffix (:data:`MESH_SUFFIXES`). A URDF that came from
inside a log has no ``urdf_dir``: it gets no mesh unless the user gives a search path. Pure
functions, no simulator import: the recorder and the ``.rrd`` writer share them.
"""

from __future__ import annotations

import os
import stat
from collections.abc import Sequence
from pathlib import Path

#: File types a mesh reference may name (compared case-insensitively).
MESH_SUFFIXES: tuple[str, ...] = (".stl", ".dae", ".obj", ".glb", ".gltf", ".ply")
#: How far up from the URDF's folder its package is looked for.
_PACKAGE_DEPTH = 4


def package_root(urdf_dir: Path) -> Path:
    """The folder of the package holding a URDF found in ``urdf_dir``: the nearest ancestor
    (up to four levels) with a ``package.xml``, else the parent of a folder named ``urdf``,
    else ``urdf_dir`` itself."""
    folder = urdf_dir.resolve()
    for candidate in [folder, *folder.parents][:_PACKAGE_DEPTH]:
        if (candidate / "package.xml").is_file():
            return candidate
    if folder.name.lower() in ("urdf", "urdfs") and folder.parent != folder:
        return folder.parent
    return folder


def _candidates(uri: str, urdf_dir: Path | None, search_paths: Sequence[Path]
                ) -> list[tuple[Path, Path]]:
    """(candidate path, its allowed root) pairs, in the order they are tried."""
    roots = [Path(s).resolve() for s in search_paths]
    if uri.startswith("package://"):
        name, _, rest = uri.removeprefix("package://").partition("/")
        if not name or not rest:
            return []
        pairs: list[tuple[Path, Path]] = []
        if urdf_dir is not None:
            for ancestor in [urdf_dir.resolve(), *urdf_dir.resolve().parents]:
                if ancestor.name == name:
                    pairs.append((ancestor / rest, ancestor))
                    break
        for root in roots:
            pairs.append((root / name / rest, root / name))
            if root.name == name:
                pairs.append((root / rest, root))
        return pairs
    if "://" in uri and not uri.startswith("file://"):
        return []  # http:// and other schemes: never fetched
    path = Path(uri.removeprefix("file://"))
    own = [package_root(urdf_dir)] if urdf_dir is not None else []
    if path.is_absolute():
        return [(path, root) for root in [*own, *roots]]
    bases = [urdf_dir.resolve()] if urdf_dir is not None else []
    return ([(bases[0] / path, own[0])] if bases else []) + [(root / path, root)
                                                             for root in roots]


def _allowed(candidate: Path, root: Path) -> Path | None:
    """The candidate's real path when it is a regular mesh file inside ``root``, else None."""
    try:
        real = candidate.resolve(strict=True)
        info = os.stat(real)
    except (OSError, RuntimeError):  # missing, a symlink loop, unreadable
        return None
    if not stat.S_ISREG(info.st_mode) or real.suffix.lower() not in MESH_SUFFIXES:
        return None
    if not real.is_relative_to(root.resolve()):
        return None
    return real


def resolve_mesh(uri: str, urdf_dir: Path | None, search_paths: Sequence[Path]) -> Path | None:
    """The mesh file a URDF reference names, or None when it is not inside an allowed root.

    Args:
        uri: the ``filename`` of a ``<mesh>`` (``package://``, ``file://``, a path).
        urdf_dir: the folder of the URDF file the user gave, or None for a URDF taken from a
            log (no filesystem meshes then, except from ``search_paths``).
        search_paths: folders the user named explicitly.
    Returns:
        The real (symlink-free) path of a regular mesh file, or None.
    """
    if not uri or "\x00" in uri:
        return None
    for candidate, root in _candidates(uri.strip(), urdf_dir, search_paths):
        found = _allowed(candidate, root)
        if found is not None:
            return found
    return None


def read_mesh(path: Path, *, max_bytes: int) -> bytes | None:
    """The bytes of a mesh :func:`resolve_mesh` returned, read without following a link
    swapped in since, refusing anything but a regular file of at most ``max_bytes``."""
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


__all__ = ["MESH_SUFFIXES", "package_root", "read_mesh", "resolve_mesh"]
