"""Reading a log file's bytes and text: decompression, encodings, line endings (docs/importers.md).

Every importer reads its file through :func:`read_source_bytes` / :func:`read_source_text`:

- gzip, xz and bzip2 files are decompressed transparently (recognised by their magic bytes,
  whatever the file name says); a corrupt or truncated archive is an error;
- a UTF-8 byte-order mark and a trailing DOS end-of-file byte (Ctrl-Z) are removed, a UTF-16
  file with a byte-order mark is decoded — logged repairs; UTF-16 without a byte-order mark,
  binary files (NUL or other control bytes) and zip archives are errors naming the first
  offending line;
- bytes that are not UTF-8 are replaced by U+FFFD (a logged repair naming the first line and
  character): harmless in a header or comment, an error naming line and column in the data;
- CRLF, CR and LF line endings are all accepted; line numbers count as an editor does.

Repairs are returned with the text, logged on the ``navlab.io`` logger and copied by the
importers into ``stream.params['import_repairs']`` and ``ImportResult.repairs``.
"""

from __future__ import annotations

import bz2
import gzip
import logging
import lzma
import re
import zlib
from dataclasses import dataclass, field
from pathlib import Path

from navlab.io.errors import ParseError

__all__ = ["SourceText", "read_source_bytes", "read_source_text"]

log = logging.getLogger("navlab.io")

_ARCHIVES = ((b"\x1f\x8b", "gzip", gzip.decompress), (b"\xfd7zXZ\x00", "xz", lzma.decompress),
             (b"BZh", "bzip2", bz2.decompress))
#: control bytes that never occur in a text log (below 0x20 except tab, LF, VT, FF, CR; DEL)
_CONTROL = re.compile("[\x00-\x08\x0e-\x1f\x7f]")


@dataclass
class SourceText:
    """A log file's text as ``lines`` (line ``i + 1`` is ``lines[i]``, no line endings), the
    ``compression`` it was stored with (``None``, ``gzip``, ``xz``, ``bzip2``) and the
    ``repairs`` made to read it."""

    path: Path
    lines: list[str]
    compression: str | None = None
    repairs: list[str] = field(default_factory=list)


def _where(text: str, pos: int) -> tuple[int, int]:
    """1-based line and character of position ``pos`` of ``text``."""
    return text.count("\n", 0, pos) + 1, pos - (text.rfind("\n", 0, pos) + 1) + 1


def read_source_bytes(path: str | Path) -> tuple[bytes, str | None]:
    """The file's bytes, decompressed if it is a gzip/xz/bzip2 file; and the compression."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ParseError("no such file", file=path) from None
    except IsADirectoryError:
        raise ParseError("is a folder, not a file", file=path) from None
    except PermissionError:
        raise ParseError("permission denied (cannot read the file)", file=path) from None
    for magic, kind, decompress in _ARCHIVES:
        if raw.startswith(magic):
            try:
                return decompress(raw), kind
            except (OSError, EOFError, lzma.LZMAError, zlib.error, ValueError) as e:
                raise ParseError(f"corrupt or truncated {kind} file ({e})", file=path) from None
    if raw.startswith(b"PK\x03\x04"):
        raise ParseError("is a zip archive; unpack it and read the file inside", file=path)
    return raw, None


def _decode(data: bytes, path: Path, repairs: list[str], strict: bool) -> str:
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        try:
            text = data.decode("utf-16")
        except UnicodeDecodeError as e:
            raise ParseError(f"UTF-16 byte-order mark but not valid UTF-16 text ({e.reason} at "
                             f"byte {e.start})", file=path) from None
        repairs.append("decoded as UTF-16 (byte-order mark); save logs as UTF-8 to avoid this")
    else:
        head = data[:4096]
        nuls = max(head[0::2].count(0), head[1::2].count(0))
        if strict and nuls > 0.2 * len(head):
            raise ParseError("looks like UTF-16 text without a byte-order mark; save it as "
                             "UTF-8", file=path, line=1)
        if data.startswith(b"\xef\xbb\xbf"):
            data = data[3:]
            repairs.append("UTF-8 byte-order mark at the start of the file removed")
        text = data.decode("utf-8", errors="replace")
        n = text.count("\ufffd") - data.count("\ufffd".encode())
        if n:
            line, col = _where(text, text.find("\ufffd"))
            repairs.append(f"{n} byte sequence(s) that are not UTF-8 replaced by U+FFFD (first "
                           f"at line {line}, character {col})")
    if text.endswith("\x1a"):
        text = text.rstrip("\x1a")
        repairs.append("DOS end-of-file character (Ctrl-Z, 0x1a) at the end removed")
    m = _CONTROL.search(text) if strict else None
    if m:
        line, col = _where(text, m.start())
        raise ParseError(f"binary data (byte 0x{ord(m.group()):02x} at character {col}), not a "
                         "text log", file=path, line=line)
    return text


def read_source_text(path: str | Path, *, strict: bool = True) -> SourceText:
    """The text lines of a log file (see the module doc); errors are :class:`ParseError`.
    ``strict=False`` leaves binary bytes in the lines (for formats that skip and count
    garbage lines, like NMEA)."""
    path = Path(path)
    data, compression = read_source_bytes(path)
    repairs: list[str] = []
    text = _decode(data, path, repairs, strict)
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    for r in repairs:
        log.warning("%s: %s", path, r)
    return SourceText(path, lines, compression, repairs)
