"""Output files, safely: every path checked before the work, every file written atomically.

:func:`check_outputs` is called by each command that writes (``simulate``, ``process``,
``export``, ``report``, ``oneclick``, ``montecarlo``, ``demo``) before it computes anything: each
output file's folder exists (or is one of the output folders to create) and takes a new file,
no output is an existing folder, no two outputs are the same file, and no output is the same
file as an input (``os.path.samefile``: hard links, symbolic links, relative and absolute
names). Errors are :class:`OutputPathError` naming the option or key, the path and what to do.

:func:`atomic_path` writes a file under a temporary name in its target folder
(``.NAME.navlab-HOST-PID-XXXXXXXX.tmp``), fsyncs it and ``os.replace``\\ s it onto the target,
so a crash or ``kill -9`` at any moment leaves the old file or the new one, never a partial
file. A new file gets the permissions ``0666 & ~umask``; a replaced file keeps its own. Writing
to a symbolic link replaces the file it points to (the link stays). Temporary files of dead
navlab processes on this host are removed by the next write into the same folder; a temporary
file is only ever removed when its name says it is navlab's, its process id is not running,
and it is a regular file of the current user.
"""

from __future__ import annotations

import contextlib
import logging
import os
import re
import socket
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path

from navlab.errors import InputError

__all__ = ["OutputPathError", "atomic_path", "atomic_write_bytes", "atomic_write_text",
           "check_outputs", "remove_stale_temporaries"]

log = logging.getLogger("navlab.outputs")
PathLike = str | os.PathLike[str]


class OutputPathError(InputError):
    """An output path that cannot or must not be written; the message says which and why."""


# --------------------------------------------------------------------------- checks


def _probe(folder: Path, label: str) -> None:
    """Create and remove a temporary file in ``folder``: the one reliable writability test
    (``os.access`` says yes to root on a read-only file system)."""
    try:
        fd, name = tempfile.mkstemp(dir=folder, prefix=".navlab-probe-")
    except OSError as e:
        raise OutputPathError(f"{label}: cannot write into the folder '{folder}' "
                              f"({e.strerror or e}); choose a writable folder") from None
    os.close(fd)
    os.unlink(name)


def _check_folder(folder: Path, label: str, to_create: bool) -> None:
    """``folder`` exists and is writable; with ``to_create``, it may be missing if its nearest
    existing ancestor is a writable folder."""
    if folder.exists():
        if not folder.is_dir():
            raise OutputPathError(f"{label}: '{folder}' is not a folder")
        _probe(folder, label)
        return
    if not to_create:
        raise OutputPathError(f"{label}: the folder '{folder}' does not exist; create it first "
                              f"(mkdir -p {folder}) or choose another path")
    anc = folder.absolute()
    while not anc.exists():
        anc = anc.parent
    if not anc.is_dir():
        raise OutputPathError(f"{label}: cannot create the folder '{folder}': '{anc}' is a "
                              "file, not a folder")
    _probe(anc, label)


def _same(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:  # one of them does not exist (yet)
        return os.path.realpath(a) == os.path.realpath(b)


def check_outputs(files: Mapping[str, PathLike | None] | None = None,
                  inputs: Mapping[str, PathLike | None] | None = None,
                  dirs: Mapping[str, PathLike | None] | None = None) -> None:
    """Refuse, before any work, outputs that cannot be written or would destroy something.

    ``files``: output files by label (the option or key the user gave, e.g. ``"-o"``,
    ``"outputs.result"``); ``dirs``: output folders by label, created (with their parents)
    when the command writes; ``inputs``: the files the command reads, by label (a key,
    ``"inputs.imu.file"``, or a phrase, ``"the dataset"``). ``None`` values are skipped.
    Raises :class:`OutputPathError`.
    """
    files = {k: Path(v) for k, v in (files or {}).items() if v is not None}
    dirs = {k: Path(v) for k, v in (dirs or {}).items() if v is not None}
    inputs = {k: Path(v) for k, v in (inputs or {}).items() if v is not None}
    for label, d in dirs.items():
        for ilabel, i in inputs.items():
            if _same(d, i):
                raise OutputPathError(f"{label}: the output folder '{d}' is {ilabel} '{i}', "
                                      "an input; choose another folder")
        _check_folder(d, label, to_create=True)
    new_dirs = [Path(os.path.realpath(d)) for d in dirs.values() if not d.exists()]
    seen: dict[str, tuple[str, Path]] = {}
    for label, f in files.items():
        if f.is_dir():
            raise OutputPathError(f"{label}: '{f}' is a folder; give a file name (e.g. "
                                  f"'{f / 'out'}{f.suffix}') or remove the folder")
        parent = Path(os.path.realpath(f.parent))
        if not any(parent == d or d in parent.parents for d in new_dirs):
            _check_folder(f.parent, label, to_create=False)
        for ilabel, i in inputs.items():
            if _same(f, i):
                raise OutputPathError(
                    f"{label}: the output '{f}' is {ilabel} '{i}', an input; writing it would "
                    "destroy the input. Choose another output name")
        key = os.path.realpath(f)
        if key in seen:
            other, op = seen[key]
            raise OutputPathError(f"{label} and {other} are the same file ('{f}', '{op}'); "
                                  "give each output its own name")
        seen[key] = (label, f)


# --------------------------------------------------------------------------- atomic writes

_HOST = re.sub(r"[^A-Za-z0-9]", "", socket.gethostname())[:32] or "host"
_TMP = re.compile(r"^\..+\.navlab-(?P<host>[A-Za-z0-9]*)-(?P<pid>\d+)-[a-z0-9_]+\.tmp$")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


def remove_stale_temporaries(folder: PathLike) -> list[Path]:
    """Remove the temporary files that killed navlab processes of this host left in
    ``folder`` (never anything else: see the module docstring); returns what was removed."""
    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    me, uid = os.getpid(), os.getuid()
    for e in entries:
        m = _TMP.match(e.name)
        if m is None or m["host"] != _HOST or int(m["pid"]) == me or _alive(int(m["pid"])):
            continue
        try:
            st = e.stat(follow_symlinks=False)
            if not e.is_file(follow_symlinks=False) or st.st_uid != uid:
                continue
            os.unlink(e.path)
        except OSError:
            continue
        log.info("removed %s, left by the killed navlab process %s", e.path, m["pid"])
        removed.append(Path(e.path))
    return removed


def _new_mode(target: Path) -> int:
    """Permission bits: those of the file being replaced, else ``0666 & ~umask``."""
    try:
        return target.stat().st_mode & 0o7777
    except OSError:
        mask = os.umask(0o022)
        os.umask(mask)
        return 0o666 & ~mask


def _fsync_dir(folder: Path) -> None:
    with contextlib.suppress(OSError):  # make the rename durable (POSIX)
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


@contextlib.contextmanager
def atomic_path(path: PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` to write the file to; on leaving the block the
    file is fsynced, given its permissions and moved onto ``path`` (``os.replace``). On an
    exception the temporary file is removed and ``path`` is left as it was."""
    target = Path(os.path.realpath(path))
    folder = target.parent
    remove_stale_temporaries(folder)
    try:
        fd, name = tempfile.mkstemp(dir=folder, prefix=f".{target.name}.navlab-{_HOST}-"
                                    f"{os.getpid()}-", suffix=".tmp")
    except OSError as e:
        raise OSError(f"{path}: cannot write: {e.strerror or e}") from None
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.chmod(tmp, _new_mode(target))
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _fsync_dir(folder)


def atomic_write_bytes(path: PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (:func:`atomic_path`); returns ``path``."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def atomic_write_text(path: PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns ``path``."""
    return atomic_write_bytes(path, text.encode("utf-8"))
