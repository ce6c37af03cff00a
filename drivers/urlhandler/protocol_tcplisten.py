"""``tcplisten://HOST:PORT``: a serial line served on a TCP port (the server side of
pyserial's ``socket://``).

Opening binds and listens (``SerialException`` naming the address when it is taken); the
first client to connect is the far end of the line, accepted lazily on the next read,
write or ``in_waiting``. Until a client is there, reads return nothing and writes are
dropped (0 bytes taken: bytes on a line nobody listens to are lost). When the client
disconnects, reads raise ``SerialException('client disconnected')``, as ``socket://``
does when its server goes: the owner closes and reopens the port (a new listener, the
next client). Line settings (baud, framing) are accepted and ignored, as by ``socket://``.
A client opens the same line with ``serial.serial_for_url("socket://HOST:PORT")``.
"""

from __future__ import annotations

import socket
import urllib.parse as urlparse

from serial.serialutil import PortNotOpenError, SerialException
from serial.urlhandler import protocol_socket


class Serial(protocol_socket.Serial):
    """The listening end of a TCP serial line (module docstring)."""

    def open(self) -> None:
        self.logger = None
        if self._port is None:
            raise SerialException("Port must be configured before it can be used.")
        if self.is_open:
            raise SerialException("Port is already open.")
        host, port = self.from_url(self.portstr)
        lst = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        try:
            lst.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            lst.bind((host, port))
            lst.listen(1)
        except OSError as exc:
            lst.close()
            raise SerialException(f"Could not open port {self.portstr}: {exc}") from None
        lst.setblocking(False)
        self._listener = lst
        self._socket = None
        self.is_open = True

    def from_url(self, url: str) -> tuple[str, int]:
        parts = urlparse.urlsplit(url)
        if parts.scheme != "tcplisten":
            raise SerialException(f"expected tcplisten://<host>:<port>, got {url!r}")
        try:
            port = parts.port
        except ValueError as exc:
            raise SerialException(f"tcplisten: {url!r}: {exc}") from None
        if not parts.hostname or port is None:
            raise SerialException(f"expected tcplisten://<host>:<port>, got {url!r}")
        return parts.hostname, port

    def _client(self) -> socket.socket | None:
        """The connected client (accepting one now if it is waiting), or None."""
        if not self.is_open:
            raise PortNotOpenError()
        if self._socket is None:
            try:
                conn, _ = self._listener.accept()
            except (BlockingIOError, InterruptedError):
                return None
            conn.setblocking(False)
            # paced bytes go out in small writes: no Nagle wait for the peer's delayed ACK
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self._socket = conn
        return self._socket

    @property
    def in_waiting(self) -> int:
        return 0 if self._client() is None else super().in_waiting

    def read(self, size: int = 1) -> bytes:
        if self._client() is None:
            return b""
        try:
            return super().read(size)
        except SerialException:
            self._drop_client()
            raise SerialException(f"{self.portstr}: client disconnected") from None

    def write(self, data: bytes) -> int:
        if self._client() is None:
            return 0
        return super().write(data)

    def reset_input_buffer(self) -> None:
        if self._client() is not None:
            super().reset_input_buffer()

    def reset_output_buffer(self) -> None:
        if self._client() is not None:
            super().reset_output_buffer()

    def fileno(self) -> int:
        sock = self._client()
        return (sock or self._listener).fileno()

    def _drop_client(self) -> None:
        if self._socket is not None:
            try:
                self._socket.close()
            except OSError:
                pass
            self._socket = None

    def close(self) -> None:
        if self.is_open:
            self._drop_client()
            self._listener.close()
            self.is_open = False

    def _reconfigure_port(self) -> None:  # line settings mean nothing on TCP
        pass

    def _update_dtr_state(self) -> None:
        pass

    def _update_rts_state(self) -> None:
        pass
