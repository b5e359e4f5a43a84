"""The tuning server's connections: aiohttp's RequestHandler with the limits it lacks.

- a request head must arrive within `header_timeout` of the connection (or of the last
  reply, between requests): a client that sends nothing, or headers a byte at a time, is
  closed (aiohttp's keep-alive timer, started at connect, does this when set short);
- at most `max_connections` at once: one more gets a 503 JSON reply and is closed;
- a client WebSocket frame must be masked (RFC 6455 5.1): an unmasked one fails the
  connection with close status 1002, before aiohttp's reader (which accepts it) sees it;
- aiohttp's own parser errors (a bad request line, header or size) are answered in the
  same JSON shape as every other refusal, with the security headers.
"""
from __future__ import annotations

import asyncio
import json
import logging
from http import HTTPStatus
from typing import Any

from aiohttp import web
from aiohttp.web_protocol import RequestHandler

from .security import add_security_headers

HEADER_TIMEOUT = 10.0  # s for a request head (and idle keep-alive)
MAX_CONNECTIONS = 128  # at once; 32 of them may be streams
_CLOSE_PROTOCOL_ERROR = b"\x88\x02\x03\xea"  # a close frame, status 1002, unmasked (server)
log = logging.getLogger("servolink.tuning")


def _busy_reply() -> bytes:
    body = json.dumps({"error": "too many connections", "name": None,
                       "hint": "close other clients of this server and retry"}).encode()
    return (b"HTTP/1.1 503 Service Unavailable\r\nContent-Type: application/json\r\n"
            b"Content-Length: " + str(len(body)).encode() + b"\r\nConnection: close\r\n"
            b"Cache-Control: no-store\r\nX-Content-Type-Options: nosniff\r\n\r\n" + body)


class _MaskedOnly:
    """Wraps aiohttp's WebSocketReader: follows the frame boundaries of the bytes fed to
    it and fails the connection at the first frame whose MASK bit is 0."""

    def __init__(self, reader: Any, handler: GuardedHandler):
        self._reader = reader
        self._handler = handler
        self._head = b""  # a frame header still incomplete
        self._skip = 0  # payload bytes of the current frame still to come
        self._failed = False

    def _masked(self, data: bytes) -> bool:
        buf = self._head + bytes(data)
        i, n = 0, len(buf)
        while True:
            if self._skip:
                take = min(self._skip, n - i)
                i += take
                self._skip -= take
                if self._skip:
                    break
            if n - i < 2:
                break
            second = buf[i + 1]
            if not second & 0x80:
                return False
            length = second & 0x7F
            extra = 2 if length == 126 else 8 if length == 127 else 0
            if n - i < 2 + extra + 4:
                break
            if extra:
                length = int.from_bytes(buf[i + 2:i + 2 + extra], "big")
            i += 2 + extra + 4
            self._skip = length
        self._head = buf[i:]
        return True

    def feed_data(self, data: Any) -> tuple[bool, bytes]:
        if self._failed:
            return False, b""
        if not self._masked(data):
            self._failed = True
            transport = self._handler.transport
            if transport is not None:
                transport.write(_CLOSE_PROTOCOL_ERROR)
            self._reader.feed_eof()  # the handler's receive loop ends
            self._handler.force_close()
            return False, b""
        return self._reader.feed_data(data)

    def feed_eof(self) -> None:
        self._reader.feed_eof()

    def __getattr__(self, name: str) -> Any:
        return getattr(self._reader, name)


class Limits:
    def __init__(self, max_connections: int = MAX_CONNECTIONS):
        self.max_connections = max_connections
        self.open = 0
        self.refused = 0


class GuardedHandler(RequestHandler):
    def __init__(self, manager: web.Server, limits: Limits, **kwargs: Any):
        super().__init__(manager, **kwargs)
        self._limits = limits
        self._counted = False

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        limits = self._limits
        if limits.open >= limits.max_connections:
            limits.refused += 1
            transport.write(_busy_reply())  # type: ignore[attr-defined]
            transport.close()
            return
        limits.open += 1
        self._counted = True
        super().connection_made(transport)

    def connection_lost(self, exc: BaseException | None) -> None:
        if not self._counted:
            return
        self._counted = False
        self._limits.open -= 1
        super().connection_lost(exc)

    def set_parser(self, parser: Any, data_received_cb: Any = None) -> None:
        super().set_parser(_MaskedOnly(parser, self), data_received_cb)

    def handle_error(self, request: Any, status: int = 500, exc: BaseException | None = None,
                     message: str | None = None) -> web.StreamResponse:
        log.debug("refused a malformed request: %s", exc)
        if request.writer.output_size > 0:  # a reply has started: only closing is left
            raise ConnectionError("the reply has started; the connection is closed")
        phrase = HTTPStatus(status).phrase if status in HTTPStatus._value2member_map_ \
            else "Error"
        detail = str(getattr(exc, "message", "") or "").splitlines()
        error = f"{status} {phrase}" + (f": {detail[0][:120]}" if detail and detail[0]
                                        and status != 500 else "")
        response = web.Response(text=json.dumps({"error": error, "name": None,
                                                 "hint": "an HTTP/1.1 request, see "
                                                         "docs/tuning-api.md"}),
                                status=status, content_type="application/json")
        add_security_headers(response, "")
        response.force_close()
        return response


def protocol_factory(server: web.Server, limits: Limits, header_timeout: float) -> Any:
    """The protocol factory for loop.create_server: `server`'s own handler options (those
    of web.Server.__call__), a short keep-alive (the head timeout) and the limits."""
    kwargs = dict(getattr(server, "_kwargs", {}))
    kwargs["keepalive_timeout"] = header_timeout
    loop = asyncio.get_running_loop()

    def make() -> GuardedHandler:
        return GuardedHandler(server, limits, loop=loop, **kwargs)

    return make
