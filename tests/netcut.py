"""A TCP proxy in front of an MQTT broker that can cut one client's link for a while.

Every process of a stack connects through it; it reads each connection's MQTT CONNECT packet
to learn the client id.  ``freeze(prefix, duration_s)`` stops moving bytes, both ways, on the
connections whose client id starts with ``prefix``: what either side sends meanwhile waits in
the kernel's socket buffers and flows when the link returns, as after a radio outage under a
TCP connection that survived it.  No process of the stack is touched or told.
"""

from __future__ import annotations

import contextlib
import socket
import threading
import time
from urllib.parse import urlparse

_CHUNK = 65536


def _read_exactly(sock: socket.socket, n: int) -> bytes:
    data = b""
    while len(data) < n:
        chunk = sock.recv(n - len(data))
        if not chunk:
            raise ConnectionError("closed during CONNECT")
        data += chunk
    return data


def read_connect(sock: socket.socket) -> tuple[bytes, str]:
    """The whole CONNECT packet and its client id (MQTT 3.1.1 or 5)."""
    header = _read_exactly(sock, 1)
    if header[0] >> 4 != 1:
        raise ConnectionError(f"first packet is type {header[0] >> 4}, not CONNECT")
    length_bytes, remaining, shift = b"", 0, 0
    while True:
        b = _read_exactly(sock, 1)
        length_bytes += b
        remaining |= (b[0] & 0x7F) << shift
        shift += 7
        if not b[0] & 0x80:
            break
    body = _read_exactly(sock, remaining)
    name_len = int.from_bytes(body[0:2], "big")
    pos = 2 + name_len
    level = body[pos]
    pos += 1 + 1 + 2  # level, flags, keep-alive
    if level == 5:
        props, shift = 0, 0
        while True:
            b = body[pos]
            pos += 1
            props |= (b & 0x7F) << shift
            shift += 7
            if not b & 0x80:
                break
        pos += props
    id_len = int.from_bytes(body[pos : pos + 2], "big")
    client_id = body[pos + 2 : pos + 2 + id_len].decode()
    return header + length_bytes + body, client_id


class FreezingProxy:
    def __init__(self, upstream_url: str) -> None:
        parsed = urlparse(upstream_url)
        self.upstream = (parsed.hostname or "127.0.0.1", parsed.port or 1883)
        self._server = socket.create_server(("127.0.0.1", 0))
        self._server.settimeout(0.2)
        self.port: int = self._server.getsockname()[1]
        self._frozen: dict[str, float] = {}
        self._lock = threading.Lock()
        self._sockets: list[socket.socket] = []
        self._closed = threading.Event()
        self.clients: list[str] = []
        self._thread = threading.Thread(target=self._accept, name="netcut", daemon=True)

    @property
    def url(self) -> str:
        return f"mqtt://127.0.0.1:{self.port}"

    def start(self) -> FreezingProxy:
        self._thread.start()
        return self

    def freeze(self, client_prefix: str, duration_s: float) -> None:
        """Cut every connection of clients whose id starts with ``client_prefix``, from now."""
        with self._lock:
            if not any(c.startswith(client_prefix) for c in self.clients):
                raise AssertionError(f"no client {client_prefix}* (have {self.clients})")
            self._frozen[client_prefix] = time.monotonic() + duration_s

    def close(self) -> None:
        self._closed.set()
        self._thread.join(timeout=2)
        self._server.close()
        with self._lock:
            for s in self._sockets:
                with contextlib.suppress(OSError):
                    s.close()

    def _hold(self, client_id: str) -> None:
        while not self._closed.is_set():
            with self._lock:
                until = max(
                    (u for p, u in self._frozen.items() if client_id.startswith(p)), default=0.0
                )
            if time.monotonic() >= until:
                return
            time.sleep(0.005)

    def _accept(self) -> None:
        while not self._closed.is_set():
            try:
                conn, _ = self._server.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            threading.Thread(target=self._serve, args=(conn,), daemon=True).start()

    def _serve(self, conn: socket.socket) -> None:
        try:
            packet, client_id = read_connect(conn)
            upstream = socket.create_connection(self.upstream, timeout=5)
            upstream.settimeout(None)
            upstream.sendall(packet)
        except OSError:
            conn.close()
            return
        with self._lock:
            self._sockets += [conn, upstream]
            self.clients.append(client_id)
        for src, dst in ((conn, upstream), (upstream, conn)):
            threading.Thread(target=self._pump, args=(src, dst, client_id), daemon=True).start()

    def _pump(self, src: socket.socket, dst: socket.socket, client_id: str) -> None:
        try:
            while True:
                data = src.recv(_CHUNK)
                if not data:
                    break
                # Held here, not before recv: bytes already on their way when the cut
                # begins wait too.
                self._hold(client_id)
                dst.sendall(data)
        except OSError:
            pass
        finally:
            for s in (src, dst):
                with contextlib.suppress(OSError):
                    s.shutdown(socket.SHUT_RDWR)
