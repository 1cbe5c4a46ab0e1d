"""Input errors versus bugs, and the exit codes of the ``navlab`` command.

An :class:`InputError` says that what the user gave — a configuration key, a scenario value, a
data file, a path — cannot be used; its message names the file and the key (``init.yaw``,
``streams.dvl.options.lever_arm``, ``sensors.gnss.errors.sigma_N``) and is all the user sees.
Every other exception escaping a command is a bug in navlab: it is shown with its traceback and
a request to report it, never dressed up as an input error.

Exit codes (``docs/cli.md``): 0 success; :data:`EXIT_INPUT` (2) usage or input error;
:data:`EXIT_INTERNAL` (1) internal error (a bug), also a RED verdict or a failed check with
``--strict``; 130 interrupted.
"""

from __future__ import annotations

import errno
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = [
    "EXIT_INPUT",
    "EXIT_INTERNAL",
    "EXIT_INTERRUPTED",
    "ConfigError",
    "InputError",
    "about",
    "input_message",
]

EXIT_INPUT = 2
"""Exit code of a usage or input error (the message says what to change)."""
EXIT_INTERNAL = 1
"""Exit code of an internal error (a bug: traceback and "please report")."""
EXIT_INTERRUPTED = 130
"""Exit code after Ctrl-C."""


class InputError(ValueError):
    """Unusable user input (configuration, scenario, data file, path); the message names the
    file and the key. The base of every navlab error class that is the user's to fix."""


class ConfigError(InputError):
    """An invalid estimator configuration; the message names every offending key path.

    Raised by the schema (:mod:`navlab.processing.config`, which exports it too) and by the
    measurement models' option checks (:func:`navlab.estimation.models.configured_model`);
    defined here so that the generic estimation core does not import the process layer."""


@contextmanager
def about(path: str | Path) -> Iterator[None]:
    """Input errors raised inside name ``path`` (the file the user gave) if they do not
    already: ``<path>: <message>``."""
    try:
        yield
    except InputError as exc:
        if str(path) in str(exc):
            raise
        raise InputError(f"{path}: {exc}") from exc


_OS_HINTS = {
    errno.ENOENT: "no such file or folder",
    errno.EISDIR: "is a folder, not a file",
    errno.ENOTDIR: "a part of the path is not a folder",
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
    errno.ENOSPC: "no space left on the device",
    errno.EROFS: "read-only file system",
}


def input_message(exc: BaseException) -> str | None:
    """The message to show for ``exc`` if it is the user's to fix, else ``None`` (a bug).

    Input errors: :class:`InputError` (every navlab configuration, scenario, dataset and
    importer error), file-system errors (``OSError``: missing file, folder, permission, full
    disk — named with the path), text that is not UTF-8 (``UnicodeDecodeError``) and running
    out of memory (``MemoryError``: the run is too large for this machine)."""
    if isinstance(exc, InputError):
        return str(exc)
    if isinstance(exc, UnicodeDecodeError):
        return (f"a file is not UTF-8 text ({exc.reason} at byte {exc.start}); save it as "
                "UTF-8 or convert it with an importer")
    if isinstance(exc, MemoryError):
        what = f" ({exc})" if str(exc) else ""
        return (f"not enough memory for this run{what}: shorten it, lower the rates or the "
                "output rate, or use a machine with more memory")
    if isinstance(exc, OSError):
        why = _OS_HINTS.get(exc.errno or -1) or exc.strerror or str(exc)
        names = [os.fspath(n) for n in (exc.filename, exc.filename2) if n is not None]
        return f"{' -> '.join(map(str, names))}: {why}" if names else why
    return None
