"""A serial link for the device blocks: any pyserial URL, writes that never block the
scheduler, reconnection with backoff, and the link's state as statistics.

The link owns one thread. The block hands it commands with `put(channel, value)`; the
thread encodes and writes them. Pending commands are kept per channel, so the queue is
bounded by the number of channels: an absolute command (a servo angle) replaces the one
still waiting on its channel (counted as `coalesced`); a relative one (stepper steps) is
merged by the block's `merge` function (the steps add up). When the link is down, absolute
commands wait (the latest is written on reconnection); relative ones are dropped and
counted (`dropped`), since a motor that missed them has not moved.

A write or read error marks the link down (`faults`, `last_error`); the thread reopens the
port after `retry_s`, doubling up to `retry_max_s`, runs the block's `on_connect` (a
handshake, configuration bytes) and counts a `reconnects`. The first open happens in
`open()`, on the caller's thread, so that a port that cannot be opened at start is an
error naming the port.
"""
from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import serial
from servolink.runtime.api.block import Block
from servolink.runtime.api.params import Param
from servolink.runtime.api.text import counted

try:  # termios.error (from tcdrain, tcsetattr on a vanished tty) is not an OSError
    from termios import error as _TermiosError
except ImportError:  # Windows
    class _TermiosError(Exception):
        pass

PORT_ERRORS = (serial.SerialException, OSError, ValueError, _TermiosError)

URL_HINT = ("accepted: a device (/dev/ttyACM0, /dev/ttyUSB0, /dev/serial/by-id/..., COM3) "
            "or a pyserial URL (loop://, socket://HOST:PORT, rfc2217://HOST:PORT, "
            "spy://DEVICE)")


def open_port(url: str, baud: int, timeout: float = 0.05) -> serial.SerialBase:
    """Open `url` with pyserial (a device name or any URL it knows)."""
    return serial.serial_for_url(url, baudrate=baud, timeout=timeout, write_timeout=1.0)


class SerialLink:
    """One serial port shared by the commands of one block (see the module docstring).

    encode(channel, value) -> bytes; on_connect(port) runs on every (re)connection before
    any command and may read and write (a handshake); on_line(bytes) receives every line
    read (a sensor); merge(old, new) -> value combines relative commands."""

    def __init__(self, url: str, baud: int, *, name: str = "serial",
                 encode: Callable[[Any, Any], bytes] | None = None,
                 on_connect: Callable[[Any], None] | None = None,
                 on_line: Callable[[bytes], None] | None = None,
                 merge: Callable[[Any, Any], Any] | None = None,
                 on_state: Callable[[bool, str], None] | None = None,
                 retry_s: float = 0.2, retry_max_s: float = 5.0, eol: bytes = b"\n",
                 read_timeout: float = 0.05):
        self.url = url
        self.baud = baud
        self.name = name
        self.encode = encode or (lambda channel, value: value)
        self.on_connect = on_connect
        self.on_line = on_line
        self.merge = merge
        self.on_state = on_state
        self.retry_s = retry_s
        self.retry_max_s = retry_max_s
        self.eol = eol
        self.read_timeout = read_timeout  # how long a read waits (writes wait that long)
        self._port: Any = None
        self._pending: dict[Any, Any] = {}
        self._latest: dict[Any, Any] = {}  # last absolute value per channel (resent)
        self._cond = threading.Condition()
        self._closing = False
        self._thread: threading.Thread | None = None
        self._buffer = b""
        self._stats: dict[str, Any] = {
            "url": url, "state": "closed", "connected": False, "opens": 0, "faults": 0,
            "reconnects": 0, "last_error": "", "commands": 0, "coalesced": 0, "dropped": 0,
            "bytes_written": 0, "lines_read": 0, "down_s": 0.0}
        self._down_since: float | None = None

    # -- the caller's side -------------------------------------------------------------
    def open(self) -> None:
        """Open the port now (raises serial.SerialException / OSError / ValueError), run
        on_connect, and start the link thread."""
        port = open_port(self.url, self.baud, self.read_timeout)
        try:
            if self.on_connect is not None:
                self.on_connect(port)
        except BaseException:
            port.close()
            raise
        self._port = port
        self._set_up()
        self._stats["opens"] += 1
        self._closing = False
        self._thread = threading.Thread(target=self._run, name=f"serial {self.url}",
                                        daemon=True)
        self._thread.start()

    def put(self, channel: Any, value: Any, absolute: bool = True) -> None:
        """Queue a command; never blocks on the port."""
        with self._cond:
            if absolute:
                self._latest[channel] = value
            if not self._stats["connected"] and not absolute:
                self._stats["dropped"] += 1
                return
            if channel in self._pending:
                if absolute or self.merge is None:
                    self._stats["coalesced"] += 1
                else:
                    value = self.merge(self._pending[channel][0], value)
            self._pending[channel] = (value, absolute)
            self._cond.notify()

    def flush(self, timeout: float = 1.0) -> bool:
        """Wait until the pending commands are written (or the link is down)."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while self._pending and self._stats["connected"]:
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(min(left, 0.02))
            return not self._pending

    def close(self, timeout: float = 1.0) -> None:
        """Write what is pending (up to `timeout`), then close the port."""
        if self._thread is not None:
            self.flush(timeout)
            with self._cond:
                self._closing = True
                self._cond.notify_all()
            self._thread.join(timeout)
            self._thread = None
        self._close_port()
        self._update_down()
        self._stats["state"] = "closed"
        self._stats["connected"] = False

    @property
    def connected(self) -> bool:
        return bool(self._stats["connected"])

    def stats(self) -> dict[str, Any]:
        with self._cond:
            self._update_down()
            return dict(self._stats)

    # -- the link thread ----------------------------------------------------------------
    def _set_up(self) -> None:
        self._stats.update(state="up", connected=True)
        self._update_down()
        self._down_since = None

    def _update_down(self) -> None:
        now = time.monotonic()
        if self._down_since is not None:
            self._stats["down_s"] += now - self._down_since
            self._down_since = now

    def _close_port(self) -> None:
        port, self._port = self._port, None
        if port is not None:
            try:
                port.close()
            except Exception:  # noqa: BLE001 - a vanished device may fail to close
                pass

    def _fault(self, exc: BaseException) -> None:
        self._close_port()
        text = f"{type(exc).__name__}: {exc}"
        with self._cond:
            self._stats.update(state="down", connected=False, last_error=text)
            self._stats["faults"] += 1
            self._down_since = time.monotonic()
            # Relative commands the device may have missed are lost, not replayed.
            lost = [ch for ch, (_, absolute) in self._pending.items() if not absolute]
            for ch in lost:
                del self._pending[ch]
            self._stats["dropped"] += len(lost)
            self._cond.notify_all()
        self._buffer = b""
        if self.on_state is not None:
            self.on_state(False, text)

    def _reconnect(self, wait: float) -> float:
        with self._cond:
            if self._cond.wait_for(lambda: self._closing, wait):
                return wait
        try:
            port = open_port(self.url, self.baud, self.read_timeout)
        except Exception:  # noqa: BLE001 - not there yet: try again later
            return min(wait * 2, self.retry_max_s)
        try:
            if self.on_connect is not None:
                self.on_connect(port)
        except Exception:  # noqa: BLE001
            try:
                port.close()
            except Exception:  # noqa: BLE001
                pass
            return min(wait * 2, self.retry_max_s)
        with self._cond:
            self._port = port
            self._set_up()
            self._stats["opens"] += 1
            self._stats["reconnects"] += 1
            for channel, value in self._latest.items():  # the latest absolute commands
                if channel not in self._pending:
                    self._pending[channel] = (value, True)
            self._cond.notify_all()
        if self.on_state is not None:
            self.on_state(True, "")
        return self.retry_s

    def _run(self) -> None:
        wait = self.retry_s
        while True:
            with self._cond:
                if self._closing:
                    return
            if self._port is None:
                wait = self._reconnect(wait)
                continue
            try:
                self._write_pending()
                if self.on_line is not None:
                    self._read()
                else:
                    with self._cond:
                        if not self._pending and not self._closing:
                            self._cond.wait(0.05)
            except Exception as exc:  # noqa: BLE001 - any port error (termios.error is
                self._fault(exc)        # not an OSError) is a fault, never a dead thread

    def _write_pending(self) -> None:
        with self._cond:
            items = list(self._pending.items())
        for channel, (value, _) in items:
            try:
                data = self.encode(channel, value)
            except Exception as exc:  # noqa: BLE001 - a block's bug is not a link fault
                with self._cond:
                    if self._pending.get(channel, (None,))[0] is value:
                        del self._pending[channel]
                    self._stats["dropped"] += 1
                    self._stats["last_error"] = f"cannot encode {value!r} for channel " \
                                                f"{channel!r}: {type(exc).__name__}: {exc}"
                continue
            if data:
                self._port.write(data)
            with self._cond:
                # Another command may have arrived for this channel meanwhile: keep it.
                if self._pending.get(channel, (None,))[0] is value:
                    del self._pending[channel]
                self._stats["commands"] += 1
                self._stats["bytes_written"] += len(data)
                self._cond.notify_all()
        if items:
            self._port.flush()

    def _read(self) -> None:
        port = self._port
        chunk = port.read(max(1, port.in_waiting))
        if not chunk:
            return
        self._buffer += chunk
        while True:
            end = self._buffer.find(self.eol)
            if end < 0:
                break
            line, self._buffer = self._buffer[:end], self._buffer[end + len(self.eol):]
            with self._cond:
                self._stats["lines_read"] += 1
            self.on_line(line.rstrip(b"\r"))
        if len(self._buffer) > 4096:  # no end of line from a babbling device
            self._buffer = self._buffer[-256:]


# -- the common part of the serial device blocks -----------------------------------------


class SerialBlock(Block):
    """Base of the serial device blocks: port, baud, reconnection, link statistics."""

    abstract = True
    port = Param("str", doc="device (/dev/ttyACM0, /dev/serial/by-id/...) or pyserial URL "
                            "(loop://, socket://HOST:PORT, rfc2217://HOST:PORT)")
    baud = Param("int", 57600, min=1, units="bit/s", doc="baud rate")
    retry_s = Param("float", 0.2, min=0, strict_min=True, units="s",
                    doc="first wait before reopening a lost port (doubles each failure)")
    retry_max_s = Param("float", 5.0, min=0, strict_min=True, units="s",
                        doc="longest wait between reopening attempts")
    on_link_loss = Param("choice", "continue", choices=("continue", "stop"),
                         doc="continue: keep ticking and reconnect; stop: end the run "
                             "with an error")

    _link: SerialLink | None = None

    def _make_link(self, **kwargs: Any) -> SerialLink:
        return SerialLink(self.port, self.baud, name=self.path, retry_s=self.retry_s,
                          retry_max_s=self.retry_max_s, on_state=self._link_state, **kwargs)

    def _open_link(self, link: SerialLink, what: str = "") -> None:
        """Open at start; a port that cannot be opened is an error naming it."""
        self._lost = ""
        try:
            link.open()
        except PORT_ERRORS as exc:
            raise self.error(f"cannot open serial port '{self.port}' at {self.baud} baud"
                             f"{what}: {exc}", param="port", hint=URL_HINT) from None
        self._link = link

    def _link_state(self, up: bool, error: str) -> None:
        if up:
            self.warn(f"serial port '{self.port}' reconnected")
        else:
            self._lost = error
            self.warn(f"serial port '{self.port}' lost ({error}); "
                      + ("the run stops" if self.on_link_loss == "stop"
                         else f"reconnecting every {self.retry_s:g} .. {self.retry_max_s:g} s"))

    def _check_link(self) -> bool:
        """Whether the link is up; raises when it is down and the graph says stop."""
        link = self._link
        if link is None:
            return False
        if not link.connected and self.on_link_loss == "stop":
            raise self.error(f"serial port '{self.port}' lost at t = {self.time:g} s: "
                             f"{self._lost or link.stats()['last_error']}",
                             param="on_link_loss",
                             hint="set on_link_loss: continue to keep running and reconnect")
        return link.connected

    def stats(self) -> dict[str, Any]:
        """The link's statistics (state, faults, reconnects, commands, ...)."""
        if self._link is not None:
            return self._link.stats()
        # after stop: the closed link's last counters, for the end-of-run report
        return dict(getattr(self, "_last_stats", None) or {"url": self.port,
                                                             "state": "closed"})

    def _close_link(self) -> None:
        link, self._link = self._link, None
        if link is None:
            return
        link.close()
        s = self._last_stats = link.stats()
        if s["faults"]:
            self.warn(f"serial port '{self.port}': {counted(s['faults'], 'fault')}, "
                      f"{counted(s['reconnects'], 'reconnection')}, down {s['down_s']:.1f} s, "
                      f"{counted(s['dropped'], 'command')} dropped")
