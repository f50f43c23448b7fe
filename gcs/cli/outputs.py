"""The files and folders a command writes, checked before it plans or flies anything.

A flight of an hour whose ``--report`` cannot be written loses its figures if the path
is found bad only at the end; so `gcs fly`, `gcs plan`, `gcs export` and `gcs campaign`
check every output path first, and refuse (exit 2, the flag named) one that is a
directory where a file goes, a file where a folder goes, under a file, in a folder they
may not write in, or the same file as one of their inputs or of another output. Missing
parent folders are no reason: the commands create them when they write.

The checks create nothing, so a refused command leaves nothing behind.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from pathlib import Path

from gcs.cli import UsageError


def _exists(path: Path) -> bool:
    try:
        return path.exists()
    except OSError:  # a parent we may not look into: the write would fail as well
        return False


def _nearest_existing(path: Path) -> Path:
    """``path`` or its closest ancestor that exists (``.`` for a relative path)."""
    for candidate in (path, *path.parents):
        if _exists(candidate):
            return candidate
    return Path(".")


def _where_problem(folder: Path) -> str | None:
    """Why files cannot be created in ``folder`` (which may not exist yet), or None."""
    existing = _nearest_existing(folder)
    if not existing.is_dir():
        return f"{existing} is a file, not a folder"
    if not os.access(existing, os.W_OK | os.X_OK):
        return f"cannot create files in {existing}: permission denied"
    return None


def file_problem(path: Path) -> str | None:
    """Why ``path`` cannot be written as a file (its parents created first), or None."""
    if _exists(path):
        if path.is_dir():
            return "is a folder, not a file"
        if not os.access(path, os.W_OK):
            return "is not writable: permission denied"
        return None
    return _where_problem(path.parent)


def folder_problem(path: Path) -> str | None:
    """Why files cannot be written into the folder ``path`` (created if missing), or None."""
    if _exists(path) and not path.is_dir():
        return "is a file, not a folder"
    return _where_problem(path)


def same_file(a: Path, b: Path) -> bool:
    """Whether ``a`` and ``b`` name one file: the same inode when both exist (a hard
    link, a symlink), else the same resolved path."""
    try:
        if _exists(a) and _exists(b):
            return os.path.samefile(a, b)
        return a.resolve() == b.resolve()
    except (OSError, RuntimeError):  # RuntimeError: a symlink loop (Python < 3.13)
        return False


def check_outputs(
    prog: str,
    files: Sequence[tuple[str, Path]] = (),
    folders: Sequence[tuple[str, Path]] = (),
    inputs: Iterable[tuple[str, Path]] = (),
) -> None:
    """UsageError (``prog: FLAG PATH: reason``) for the first output that cannot be written.

    ``files`` and ``folders`` are (flag, path) of what the command writes; ``inputs``
    (name, path) what it reads, which no output may overwrite.
    """
    for flag, path in files:
        if (why := file_problem(path)) is not None:
            raise UsageError(f"{prog}: {flag} {path}: {why}")
    for flag, path in folders:
        if (why := folder_problem(path)) is not None:
            raise UsageError(f"{prog}: {flag} {path}: {why}")
    read = list(inputs)
    for i, (flag, path) in enumerate(files):
        for name, source in read:
            if same_file(path, source):
                raise UsageError(f"{prog}: {flag} {path} is {name}: it would be overwritten")
        for other_flag, other in [*files[:i], *folders]:
            if same_file(path, other):
                raise UsageError(f"{prog}: {flag} {path} is also written by {other_flag}")


def make_parent(path: Path) -> None:
    """Create ``path``'s parent folders (OSError as ``mkdir`` raises it)."""
    path.parent.mkdir(parents=True, exist_ok=True)


def mission_input(text: str) -> list[tuple[str, Path]]:
    """The MISSION argument as an input no output may overwrite (none when it does not
    resolve: reading it says why, later)."""
    from gcs.core.resources import resolve_mission

    try:
        return [("the mission", resolve_mission(text))]
    except FileNotFoundError:
        return []
