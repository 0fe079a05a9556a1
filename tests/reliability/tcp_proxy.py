"""A TCP forwarder for the dependency-cut tests: the service talks to PostgreSQL or Redis
through it, and the test cuts it (the machine's own services are never touched).

``cut("refuse")`` closes every open connection (both ends see the close) and stops
listening, so new connections are refused at once; ``cut("blackhole")`` closes every open
connection but keeps accepting, and holds the new ones without forwarding a byte (what a
client sees of a peer behind a dead route: the connect succeeds, no answer ever comes).
``restore()`` forwards again on the same port.
"""

from __future__ import annotations

import socket
import threading
from typing import Literal

Mode = Literal["refuse", "blackhole"]


class TcpProxy:
    """Forward ``127.0.0.1:<port>`` to ``upstream`` (host, port); a context manager.

    Parameters
    ----------
    upstream : tuple of (str, int)
        Where connections are forwarded to.
    """

    def __init__(self, upstream: tuple[str, int]) -> None:
        self.upstream = upstream
        self._lock = threading.Lock()
        self._open: set[socket.socket] = set()  # both ends of every forwarded connection
        self._held: list[socket.socket] = []  # connections accepted while blackholed
        self._mode: Mode | None = None
        self._stopped = False
        self.accepted = 0  # connections accepted in all (forwarded or held)
        self._listener: socket.socket | None = None
        self._listen(0)
        assert self._listener is not None
        self.port: int = self._listener.getsockname()[1]

    # --- control ---------------------------------------------------------------------------

    def cut(self, mode: Mode = "refuse") -> None:
        """Close every open connection; refuse or blackhole new ones until :meth:`restore`."""
        with self._lock:
            self._mode = mode
            doomed = list(self._open)
            self._open.clear()
            listener = self._listener if mode == "refuse" else None
            if listener is not None:
                self._listener = None
        for s in doomed:
            _close(s)
        if listener is not None:
            _close(listener)

    def restore(self) -> None:
        """Forward new connections again (the held ones are closed)."""
        with self._lock:
            mode, self._mode = self._mode, None
            held, self._held = self._held, []
        for s in held:
            _close(s)
        if mode == "refuse":
            self._listen(self.port)

    def close(self) -> None:
        with self._lock:
            self._stopped = True
            doomed = [*self._open, *self._held]
            listener, self._listener = self._listener, None
        for s in doomed:
            _close(s)
        if listener is not None:
            _close(listener)

    def __enter__(self) -> TcpProxy:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def connections(self) -> int:
        """Forwarded connections open now (each counted once)."""
        with self._lock:
            return len(self._open) // 2

    # --- forwarding ------------------------------------------------------------------------

    def _listen(self, port: int) -> None:
        srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        srv.bind(("127.0.0.1", port))
        srv.listen(128)
        with self._lock:
            self._listener = srv
        threading.Thread(target=self._accept, args=(srv,), daemon=True, name="proxy-accept").start()

    def _accept(self, srv: socket.socket) -> None:
        while True:
            try:
                client, _ = srv.accept()
            except OSError:  # the listener was closed (cut or close)
                return
            with self._lock:
                self.accepted += 1
                if self._stopped or self._mode == "refuse":
                    client.close()
                    continue
                if self._mode == "blackhole":
                    self._held.append(client)
                    continue
            try:
                server = socket.create_connection(self.upstream, timeout=5)
                server.settimeout(None)
            except OSError:
                client.close()
                continue
            with self._lock:
                if self._mode is not None or self._stopped:  # cut while connecting
                    _close(client)
                    _close(server)
                    continue
                self._open.update((client, server))
            for a, b in ((client, server), (server, client)):
                threading.Thread(target=self._pump, args=(a, b), daemon=True).start()

    def _pump(self, src: socket.socket, dst: socket.socket) -> None:
        try:
            while True:
                data = src.recv(65536)
                if not data:
                    break
                dst.sendall(data)
        except OSError:
            pass
        finally:
            with self._lock:
                self._open.discard(src)
                self._open.discard(dst)
            _close(src)
            _close(dst)


def _close(s: socket.socket) -> None:
    """Shut both directions first, so a thread blocked in recv() on it wakes up."""
    try:
        s.shutdown(socket.SHUT_RDWR)
    except OSError:
        pass
    try:
        s.close()
    except OSError:
        pass
