"""A minimal threaded TCP server on 127.0.0.1 for the device simulators.

A device simulator subclasses :class:`DeviceServer` and implements
:meth:`DeviceServer.serve_client`, which talks to one connected client (the driver, through
``socket://127.0.0.1:PORT``) until the client leaves or :attr:`stopping` is set.  Port 0
picks a free ephemeral port (read it back from :attr:`port`).  Every loop is bounded by
socket timeouts, so :meth:`stop` returns promptly.
"""

from __future__ import annotations

import socket
import threading


class DeviceServer:
    """Threaded TCP server for one simulated device (one client at a time, like a cable).

    Args:
        port: TCP port on ``host``; 0 for a free ephemeral port.
        host: interface to bind; 127.0.0.1 keeps the simulator local.
    """

    def __init__(self, port: int = 0, host: str = "127.0.0.1"):
        self.host = host
        self._requested_port = int(port)
        self._sock: socket.socket | None = None
        self._threads: list[threading.Thread] = []
        self.stopping = threading.Event()
        self.port: int | None = None
        self.n_clients = 0

    @property
    def url(self) -> str:
        """The pyserial URL of this simulator (``socket://127.0.0.1:PORT``)."""
        return f"socket://{self.host}:{self.port}"

    def start(self) -> DeviceServer:
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind((self.host, self._requested_port))
        except OSError as exc:
            sock.close()
            raise OSError(f"cannot listen on {self.host}:{self._requested_port} ({exc}); "
                          "pick another --port or 0 for a free one") from None
        sock.listen(1)
        sock.settimeout(0.1)
        self._sock = sock
        self.port = sock.getsockname()[1]
        t = threading.Thread(target=self._accept_loop, name=f"{type(self).__name__}-accept",
                             daemon=True)
        t.start()
        self._threads.append(t)
        return self

    def _accept_loop(self) -> None:
        while not self.stopping.is_set():
            try:
                conn, _ = self._sock.accept()
            except TimeoutError:
                continue
            except OSError:
                break
            conn.settimeout(0.02)
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self.n_clients += 1
            t = threading.Thread(target=self._client, args=(conn,), daemon=True,
                                 name=f"{type(self).__name__}-client")
            t.start()
            self._threads.append(t)

    def _client(self, conn: socket.socket) -> None:
        try:
            self.serve_client(conn)
        except OSError:
            pass  # the client went away: the device just waits for the next one
        finally:
            conn.close()

    def serve_client(self, conn: socket.socket) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def stop(self, timeout: float = 2.0) -> None:
        """Stop accepting, end the client loops and join the threads."""
        self.stopping.set()
        if self._sock is not None:
            self._sock.close()
        for t in self._threads:
            t.join(timeout)
        self._threads.clear()

    def serve_forever(self) -> None:
        """Block until KeyboardInterrupt (for ``shellgrip rig simulate``)."""
        try:
            while not self.stopping.wait(0.5):
                pass
        except KeyboardInterrupt:
            pass
        finally:
            self.stop()

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
