"""Byte transports for the rig drivers: pyserial URLs, and a scripted fake for tests.

A driver talks to a *transport*: any object with the small pyserial subset

* ``write(data: bytes) -> int``
* ``read(size: int) -> bytes`` (returns fewer bytes, possibly ``b""``, when its
  ``timeout`` in seconds expires)
* ``reset_input_buffer()``, ``close()`` and a settable ``timeout`` attribute (s).

:func:`open_port` opens any pyserial URL (``/dev/ttyUSB0``, ``COM3``,
``socket://127.0.0.1:5001``, ``loop://``) through :func:`serial.serial_for_url`, so the
same driver runs against a device, a TCP simulator or a loopback.  :class:`ScriptedTransport`
replays an exact conversation (PyMeasure-style protocol tests): each exchange is the bytes
the driver must send and the bytes the device answers; a wrong byte raises at once and
:meth:`ScriptedTransport.assert_all_used` fails if an exchange was never reached.
"""

from __future__ import annotations

import time
from collections.abc import Iterable


def open_port(url: str, baudrate: int = 9600, timeout: float = 0.05, xonxoff: bool = False,
              **kw):
    """Open a pyserial URL or device name; returns a ``serial.Serial``-like object.

    Args:
        url: device (``/dev/ttyUSB0``, ``COM3``) or URL (``socket://HOST:PORT``, ``loop://``).
        baudrate: bits per second (ignored by socket:// and loop://).
        timeout: read timeout (s) of a single ``read`` call.
        xonxoff: software flow control (some PHD Ultra setups enable it).
    """
    import serial

    try:
        return serial.serial_for_url(url, baudrate=baudrate, timeout=timeout, xonxoff=xonxoff,
                                     bytesize=8, parity="N", stopbits=1, **kw)
    except (serial.SerialException, ValueError) as exc:
        raise OSError(f"cannot open port {url!r}: {exc}. Check the device name or URL "
                      "(e.g. /dev/ttyUSB0, COM3, socket://127.0.0.1:5001)") from None


class ScriptError(AssertionError):
    """The driver deviated from the scripted conversation."""


class ScriptedTransport:
    """A fake transport that replays a scripted conversation byte for byte.

    Args:
        exchanges: sequence of ``(sent, reply)`` byte strings, in order.  The driver must
            write exactly ``sent`` (possibly over several ``write`` calls); then ``reply``
            becomes readable.  A ``reply`` of ``None`` models a device that stays silent.
        timeout: the read timeout (s); a read with nothing to give waits at most this long
            (capped at 10 ms so tests stay fast) and returns ``b""``.

    Use :meth:`assert_all_used` (or the context manager) at the end of a test.
    """

    def __init__(self, exchanges: Iterable[tuple[bytes, bytes | None]], timeout: float = 0.05):
        self._script = [(bytes(s), None if r is None else bytes(r)) for s, r in exchanges]
        self._pos = 0          # index of the exchange being sent
        self._sent = b""       # bytes of the current exchange received so far
        self._rx = bytearray()  # bytes waiting to be read by the driver
        self.timeout = timeout
        self.closed = False
        self.log: list[tuple[str, bytes]] = []

    # -- transport API -------------------------------------------------------------------
    def write(self, data: bytes) -> int:
        data = bytes(data)
        self.log.append(("write", data))
        for b in data:
            if self._pos >= len(self._script):
                raise ScriptError(f"unexpected write {data!r}: the script is exhausted "
                                  f"(after {len(self._script)} exchanges)")
            want, reply = self._script[self._pos]
            self._sent += bytes([b])
            if not want.startswith(self._sent):
                raise ScriptError(f"exchange {self._pos}: expected {want!r}, driver sent "
                                  f"{self._sent!r}")
            if self._sent == want:
                if reply is not None:
                    self._rx.extend(reply)
                self._pos += 1
                self._sent = b""
        return len(data)

    def read(self, size: int = 1) -> bytes:
        if not self._rx:
            time.sleep(min(self.timeout or 0.0, 0.01))
            return b""
        out = bytes(self._rx[:size])
        del self._rx[:size]
        self.log.append(("read", out))
        return out

    @property
    def in_waiting(self) -> int:
        return len(self._rx)

    def reset_input_buffer(self) -> None:
        self._rx.clear()

    def close(self) -> None:
        self.closed = True

    # -- test API ------------------------------------------------------------------------
    @property
    def unused(self) -> list[tuple[bytes, bytes | None]]:
        """The exchanges not yet completed."""
        return self._script[self._pos:]

    def assert_all_used(self) -> None:
        """Fail if any scripted exchange was never sent or a reply was left unread."""
        if self._pos < len(self._script):
            raise ScriptError(f"{len(self._script) - self._pos} scripted exchange(s) unused, "
                              f"next expected {self._script[self._pos][0]!r}")
        if self._rx:
            raise ScriptError(f"reply bytes left unread: {bytes(self._rx)!r}")

    def __enter__(self) -> ScriptedTransport:
        return self

    def __exit__(self, exc_type, *rest) -> None:
        if exc_type is None:
            self.assert_all_used()
