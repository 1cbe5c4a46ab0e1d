"""Sources and sinks of lines: UDP, TCP (client or server), files, pipes, stdin/stdout.

A spec is URL-like (``docs/realtime.md``):

=========================  ===================================================================
``udp://HOST:PORT``        source: bind and receive (``udp://:5000`` every interface);
                           sink: send datagrams to HOST:PORT (lines packed up to ``max`` bytes)
``tcp://HOST:PORT``        connect to a server (retried for ``wait`` seconds, default 10)
``tcp-listen://HOST:PORT`` serve: a source reads every client that connects, a sink sends to
                           every connected client (``wait=N``: wait up to N s for the first)
``file:PATH``              a file or a named pipe (``-``: stdin or stdout)
=========================  ===================================================================

A ``nmea+`` prefix (``nmea+udp://:10110``) makes the lines NMEA 0183 instead of the JSON-lines
protocol (a ``.nmea``/``.nma`` file is NMEA by its name); ``?key=value&…`` adds options
(``?name=gnss&date=2026-12-20`` for an NMEA input, ``?talker=IN`` for an NMEA output). Port 0
binds a free port (see ``address``). Only the standard library is used (``socket``,
``selectors``).

A source hands out ``(peer, line, t_recv)``: the sender (address or file), one line without
its end, and the ``time.perf_counter()`` of its arrival. A *live* source (socket, pipe,
terminal) is waited for with a selector; a regular file is read on demand.
"""

from __future__ import annotations

import contextlib
import os
import selectors
import socket
import stat
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO
from urllib.parse import parse_qsl, urlsplit

from navlab.errors import InputError

__all__ = ["Sink", "Source", "Spec", "SpecError", "open_sink", "open_source", "parse_spec"]

class SpecError(InputError):
    """A source or sink spec that cannot be used (names the spec)."""


@dataclass(frozen=True)
class Spec:
    """A parsed spec: ``scheme`` (udp, tcp, tcp-listen, file, stdio), ``fmt`` (json, nmea),
    ``host``/``port`` or ``path``, and the ``?`` ``options``."""

    text: str
    scheme: str
    fmt: str = "json"
    host: str = ""
    port: int = 0
    path: str = ""
    options: dict[str, str] = field(default_factory=dict)

    def option(self, key: str, default: Any = None, conv: Any = str) -> Any:
        if key not in self.options:
            return default
        try:
            return conv(self.options[key])
        except ValueError as exc:
            raise SpecError(f"{self.text}: option {key}={self.options[key]!r}: {exc}") from None


def parse_spec(text: str, *, allowed: tuple[str, ...] = ("json", "nmea")) -> Spec:
    """Parse a source/sink spec (see the module doc); :class:`SpecError` naming it."""
    if not isinstance(text, str) or not text.strip():
        raise SpecError("an empty source/sink spec; give udp://HOST:PORT, tcp://HOST:PORT, "
                        "tcp-listen://HOST:PORT, file:PATH or -")
    rest = text.strip()
    fmt = None
    for f in ("nmea", "json"):
        if rest.startswith(f + "+"):
            fmt, rest = f, rest[len(f) + 1:]
    options: dict[str, str] = {}
    if "?" in rest:
        rest, _, query = rest.partition("?")
        try:
            options = dict(parse_qsl(query, keep_blank_values=True, strict_parsing=True))
        except ValueError:
            raise SpecError(f"{text}: options after '?' are key=value&key=value") from None
    if rest == "-":
        spec = Spec(text, "stdio", fmt or "json", options=options)
    elif rest.startswith("file:"):
        path = rest[5:].removeprefix("//")
        if not path:
            raise SpecError(f"{text}: file: needs a path (file:PATH)")
        if fmt is None and Path(path).suffix.lower() in (".nmea", ".nma"):
            fmt = "nmea"
        spec = Spec(text, "file", fmt or "json", path=path, options=options)
    elif "://" in rest:
        scheme = rest.split("://", 1)[0].lower()
        if scheme not in ("udp", "tcp", "tcp-listen"):
            raise SpecError(f"{text}: unknown scheme {scheme!r}; use udp://, tcp://, "
                            "tcp-listen://, file:PATH or -")
        u = urlsplit("x" + rest[len(scheme):])  # urlsplit cannot take 'tcp-listen'
        try:
            port = u.port
        except ValueError as exc:
            raise SpecError(f"{text}: {exc}") from None
        if port is None or u.path not in ("", "/"):
            raise SpecError(f"{text}: expected {scheme}://HOST:PORT (HOST may be empty)")
        spec = Spec(text, scheme, fmt or "json", host=u.hostname or "", port=port,
                    options=options)
    else:
        raise SpecError(f"{text}: not a source/sink spec; use udp://HOST:PORT, "
                        "tcp://HOST:PORT, tcp-listen://HOST:PORT, file:PATH or - (a file "
                        "path is written file:PATH)")
    if spec.fmt not in allowed:
        raise SpecError(f"{text}: {spec.fmt} lines are not possible here (only "
                        f"{', '.join(allowed)})")
    return spec


def _split(buf: bytearray, data: bytes) -> list[bytes]:
    """Append ``data`` to ``buf`` and take out its complete lines."""
    buf += data
    if b"\n" not in data:
        return []
    *lines, tail = bytes(buf).split(b"\n")
    buf[:] = tail
    return lines


# --------------------------------------------------------------------------- sources


class Source:
    """Lines from one spec. ``live``: arrives on its own clock (register with a selector);
    ``done``: no more lines will come (end of file, closed connection)."""

    live = True

    def __init__(self, spec: Spec) -> None:
        self.spec = spec
        self.done = False
        self.lines_in = 0
        self.bytes_in = 0

    @property
    def name(self) -> str:
        return self.spec.text

    def register(self, sel: selectors.BaseSelector) -> None:
        """Register the source's descriptors (their ``data`` is this source)."""

    def read(self, key: Any = None) -> list[tuple[str, bytes, float]]:
        """What is there now, without blocking: ``(peer, line, t_recv)``."""
        raise NotImplementedError

    def close(self) -> None:
        """Release the descriptors."""

    def _count(self, out: list[tuple[str, bytes, float]], nbytes: int) -> None:
        self.lines_in += len(out)
        self.bytes_in += nbytes


class UdpSource(Source):
    """Datagrams of lines on a bound UDP socket (every datagram holds whole lines)."""

    def __init__(self, spec: Spec) -> None:
        super().__init__(spec)
        fam = socket.AF_INET6 if ":" in spec.host else socket.AF_INET
        self.sock = socket.socket(fam, socket.SOCK_DGRAM)
        with contextlib.suppress(OSError):  # a deep buffer rides out bursts
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        try:
            self.sock.bind((spec.host, spec.port))
        except OSError as exc:
            self.sock.close()
            raise SpecError(f"{spec.text}: cannot bind ({exc.strerror})") from None
        self.sock.setblocking(False)
        self.address = self.sock.getsockname()[:2]

    def register(self, sel: selectors.BaseSelector) -> None:
        sel.register(self.sock, selectors.EVENT_READ, self)

    def read(self, key: Any = None) -> list[tuple[str, bytes, float]]:
        out: list[tuple[str, bytes, float]] = []
        n = 0
        while True:
            try:
                data, addr = self.sock.recvfrom(1 << 16)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # e.g. ICMP port unreachable of an earlier send; keep going
                continue
            t = time.perf_counter()
            n += len(data)
            peer = f"{addr[0]}:{addr[1]}"
            out.extend((peer, ln, t) for ln in data.split(b"\n") if ln)
        self._count(out, n)
        return out

    def close(self) -> None:
        self.sock.close()


class _Conn:
    """One byte-stream connection (TCP socket or pipe) cut into lines."""

    def __init__(self, fd: Any, peer: str) -> None:
        self.fd, self.peer, self.buf = fd, peer, bytearray()


class _StreamSource(Source):
    """A source of byte-stream connections (TCP client/server, pipe)."""

    def __init__(self, spec: Spec) -> None:
        super().__init__(spec)
        self.conns: dict[int, _Conn] = {}
        self.sel: selectors.BaseSelector | None = None

    def _add(self, conn: _Conn) -> None:
        if isinstance(conn.fd, socket.socket):
            conn.fd.setblocking(False)
        else:
            os.set_blocking(conn.fd.fileno(), False)
        self.conns[conn.fd.fileno()] = conn
        if self.sel is not None:
            self.sel.register(conn.fd, selectors.EVENT_READ, self)

    def register(self, sel: selectors.BaseSelector) -> None:
        self.sel = sel
        for c in self.conns.values():
            sel.register(c.fd, selectors.EVENT_READ, self)

    def _recv(self, c: _Conn) -> bytes:
        return c.fd.recv(1 << 16)

    def _drop(self, c: _Conn) -> None:
        if self.sel is not None:
            with contextlib.suppress(KeyError, ValueError):
                self.sel.unregister(c.fd)
        del self.conns[c.fd.fileno()]
        c.fd.close()

    def _closed(self) -> None:
        """Called when a connection ends."""

    def read(self, key: Any = None) -> list[tuple[str, bytes, float]]:
        conns = list(self.conns.values()) if key is None else \
            [c for c in self.conns.values() if c.fd.fileno() == key.fd]
        out: list[tuple[str, bytes, float]] = []
        n = 0
        for c in conns:
            while True:
                try:
                    data = self._recv(c)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:
                    data = b""
                t = time.perf_counter()
                if not data:
                    if c.buf:
                        out.append((c.peer, bytes(c.buf), t))
                    self._drop(c)
                    self._closed()
                    break
                n += len(data)
                out.extend((c.peer, ln, t) for ln in _split(c.buf, data))
                if len(data) < 1 << 16:  # all there was (the selector reports the rest)
                    break
        self._count(out, n)
        return out

    def close(self) -> None:
        for c in list(self.conns.values()):
            self._drop(c)


def _connect(spec: Spec) -> socket.socket:
    wait = spec.option("wait", 10.0, float)
    t_end = time.monotonic() + wait
    host = spec.host or "127.0.0.1"
    while True:
        try:
            s = socket.create_connection((host, spec.port), timeout=5.0)
            s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            return s
        except OSError as exc:
            if time.monotonic() >= t_end:
                raise SpecError(f"{spec.text}: cannot connect to {host}:{spec.port} "
                                f"({exc.strerror or exc}) within {wait:g} s") from None
            time.sleep(0.05)


class TcpClientSource(_StreamSource):
    """Lines from a TCP server we connect to; done when it closes the connection."""

    def __init__(self, spec: Spec) -> None:
        super().__init__(spec)
        s = _connect(spec)
        self._add(_Conn(s, f"{spec.host or '127.0.0.1'}:{spec.port}"))

    def _closed(self) -> None:
        self.done = not self.conns


class TcpListenSource(_StreamSource):
    """Lines from every client of a listening TCP socket; done when every client that
    connected has closed (after at least one)."""

    def __init__(self, spec: Spec) -> None:
        super().__init__(spec)
        self.server = _listen(spec)
        self.address = self.server.getsockname()[:2]
        self.clients = 0

    def register(self, sel: selectors.BaseSelector) -> None:
        super().register(sel)
        sel.register(self.server, selectors.EVENT_READ, self)

    def read(self, key: Any = None) -> list[tuple[str, bytes, float]]:
        if key is None or key.fd == self.server.fileno():
            self._accept()
            if key is not None:
                return []
        return super().read(key)

    def _accept(self) -> None:
        while True:
            try:
                s, addr = self.server.accept()
            except (BlockingIOError, InterruptedError):
                return
            self.clients += 1
            self._add(_Conn(s, f"{addr[0]}:{addr[1]}"))

    def _closed(self) -> None:
        self.done = self.clients > 0 and not self.conns

    def close(self) -> None:
        super().close()
        self.server.close()


def _listen(spec: Spec) -> socket.socket:
    fam = socket.AF_INET6 if ":" in spec.host else socket.AF_INET
    srv = socket.socket(fam, socket.SOCK_STREAM)
    srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        srv.bind((spec.host, spec.port))
    except OSError as exc:
        srv.close()
        raise SpecError(f"{spec.text}: cannot listen ({exc.strerror})") from None
    srv.listen(8)
    srv.setblocking(False)
    return srv


class _FdConn:
    """A file object as a connection with ``recv``."""

    def __init__(self, f: BinaryIO) -> None:
        self.f = f

    def fileno(self) -> int:
        return self.f.fileno()

    def recv(self, n: int) -> bytes:
        return os.read(self.f.fileno(), n)

    def close(self) -> None:
        if self.f is not sys.stdin.buffer:
            self.f.close()


class PipeSource(_StreamSource):
    """Lines from a pipe, FIFO or terminal (stdin included); done at end of file."""

    def __init__(self, spec: Spec, f: BinaryIO, peer: str) -> None:
        super().__init__(spec)
        self._add(_Conn(_FdConn(f), peer))

    def _closed(self) -> None:
        self.done = True


class FileSource(Source):
    """Lines of a regular file, read on demand (``block`` lines at a time)."""

    live = False

    def __init__(self, spec: Spec, f: BinaryIO, peer: str, block: int = 4096) -> None:
        super().__init__(spec)
        self.f, self.peer, self.block = f, peer, block

    def read(self, key: Any = None) -> list[tuple[str, bytes, float]]:
        out: list[tuple[str, bytes, float]] = []
        n = 0
        for _ in range(self.block):
            ln = self.f.readline()
            if not ln:
                self.done = True
                break
            n += len(ln)
            out.append((self.peer, ln.rstrip(b"\r\n"), time.perf_counter()))
        self._count(out, n)
        return out

    def close(self) -> None:
        if self.f is not sys.stdin.buffer:
            self.f.close()


def open_source(spec: Spec | str) -> Source:
    """The source of a spec (sockets bound or connected now)."""
    spec = parse_spec(spec) if isinstance(spec, str) else spec
    if spec.scheme == "udp":
        return UdpSource(spec)
    if spec.scheme == "tcp":
        return TcpClientSource(spec)
    if spec.scheme == "tcp-listen":
        return TcpListenSource(spec)
    if spec.scheme == "stdio":
        f, peer = sys.stdin.buffer, "stdin"
    else:
        try:
            f = open(spec.path, "rb")
        except OSError as exc:
            raise SpecError(f"{spec.text}: cannot open {spec.path} ({exc.strerror})") from None
        peer = spec.path
    if stat.S_ISREG(os.fstat(f.fileno()).st_mode):
        return FileSource(spec, f, peer)
    return PipeSource(spec, f, peer)


# --------------------------------------------------------------------------- sinks


class Sink:
    """Where lines go. :meth:`write` takes complete lines (each ending with a newline)."""

    def __init__(self, spec: Spec) -> None:
        self.spec = spec
        self.lines_out = 0
        self.bytes_out = 0
        self.errors = 0

    @property
    def name(self) -> str:
        return self.spec.text

    def write(self, lines: list[bytes]) -> None:
        raise NotImplementedError

    def close(self) -> None:
        """Flush and release."""


class UdpSink(Sink):
    """Datagrams to HOST:PORT, consecutive lines packed up to ``max`` bytes (default 8192)."""

    def __init__(self, spec: Spec) -> None:
        super().__init__(spec)
        host = spec.host or "127.0.0.1"
        fam = socket.AF_INET6 if ":" in host else socket.AF_INET
        self.sock = socket.socket(fam, socket.SOCK_DGRAM)
        self.addr = (host, spec.port)
        if spec.port == 0:
            raise SpecError(f"{spec.text}: a UDP sink needs the receiver's port")
        self.max = spec.option("max", 8192, int)
        if not 64 <= self.max <= 65000:
            raise SpecError(f"{spec.text}: max={self.max}: a datagram of 64…65000 bytes")

    def write(self, lines: list[bytes]) -> None:
        pack: list[bytes] = []
        size = 0
        for ln in lines:
            if pack and size + len(ln) > self.max:
                self._send(b"".join(pack))
                pack, size = [], 0
            pack.append(ln)
            size += len(ln)
        if pack:
            self._send(b"".join(pack))
        self.lines_out += len(lines)

    def _send(self, data: bytes) -> None:
        try:
            self.sock.sendto(data, self.addr)
            self.bytes_out += len(data)
        except OSError:  # nobody listening (ICMP), buffer full: datagrams may be lost
            self.errors += 1

    def close(self) -> None:
        self.sock.close()


class TcpClientSink(Sink):
    """Lines to a TCP server (blocking writes: a slow reader slows the sender)."""

    def __init__(self, spec: Spec) -> None:
        super().__init__(spec)
        self.sock: socket.socket | None = _connect(spec)
        self.sock.settimeout(None)

    def write(self, lines: list[bytes]) -> None:
        if self.sock is None:
            self.errors += len(lines)
            return
        data = b"".join(lines)
        try:
            self.sock.sendall(data)
        except OSError:
            self.errors += len(lines)
            self.sock.close()
            self.sock = None
            return
        self.lines_out += len(lines)
        self.bytes_out += len(data)

    def close(self) -> None:
        if self.sock is not None:
            with contextlib.suppress(OSError):
                self.sock.shutdown(socket.SHUT_WR)
            self.sock.close()


class TcpListenSink(Sink):
    """Lines to every client of a listening socket (``wait=N``: :meth:`wait_client` waits up
    to N s for the first). A client that cannot keep up within ``timeout`` s is dropped."""

    def __init__(self, spec: Spec) -> None:
        super().__init__(spec)
        self.server = _listen(spec)
        self.address = self.server.getsockname()[:2]
        self.clients: list[socket.socket] = []
        self.timeout = spec.option("timeout", 5.0, float)

    def _accept(self) -> None:
        while True:
            try:
                s, _ = self.server.accept()
            except (BlockingIOError, InterruptedError):
                return
            s.setblocking(True)
            s.settimeout(self.timeout)
            s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self.clients.append(s)

    def wait_client(self, seconds: float | None = None) -> bool:
        """Wait up to ``seconds`` (default: the spec's ``wait``, else 0) for a client."""
        seconds = self.spec.option("wait", 0.0, float) if seconds is None else seconds
        t_end = time.monotonic() + seconds
        while True:
            self._accept()
            if self.clients or time.monotonic() >= t_end:
                return bool(self.clients)
            time.sleep(0.01)

    def write(self, lines: list[bytes]) -> None:
        self._accept()
        data = b"".join(lines)
        for s in list(self.clients):
            try:
                s.sendall(data)
            except OSError:
                self.errors += 1
                self.clients.remove(s)
                s.close()
        self.lines_out += len(lines)
        self.bytes_out += len(data) * len(self.clients)

    def close(self) -> None:
        for s in self.clients:
            with contextlib.suppress(OSError):
                s.shutdown(socket.SHUT_WR)
            s.close()
        self.server.close()


class FileSink(Sink):
    """Lines to a file, named pipe or stdout (flushed after every write)."""

    def __init__(self, spec: Spec) -> None:
        super().__init__(spec)
        if spec.scheme == "stdio":
            self.f: BinaryIO = sys.stdout.buffer
        else:
            try:
                self.f = open(spec.path, "ab" if spec.option("append") == "1" else "wb")
            except OSError as exc:
                raise SpecError(f"{spec.text}: cannot write {spec.path} ({exc.strerror})"
                                ) from None

    def write(self, lines: list[bytes]) -> None:
        data = b"".join(lines)
        try:
            self.f.write(data)
            self.f.flush()
        except BrokenPipeError:
            self.errors += len(lines)
            return
        self.lines_out += len(lines)
        self.bytes_out += len(data)

    def close(self) -> None:
        if self.f is not sys.stdout.buffer:
            self.f.close()
        else:
            with contextlib.suppress(BrokenPipeError):
                self.f.flush()


def open_sink(spec: Spec | str) -> Sink:
    """The sink of a spec (connected or listening now)."""
    spec = parse_spec(spec) if isinstance(spec, str) else spec
    if spec.scheme == "udp":
        return UdpSink(spec)
    if spec.scheme == "tcp":
        return TcpClientSink(spec)
    if spec.scheme == "tcp-listen":
        return TcpListenSink(spec)
    return FileSink(spec)
