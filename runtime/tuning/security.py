"""The gate every tuning request passes: token, Host, Origin and per-run secret checks,
body limits and types, the security headers of every reply, and the translation of any
refusal (ours or aiohttp's) into a JSON error reply (docs/tuning-api.md, Security).

The server can change a running model, so a request is authorized before its handler
runs, and a body is read with a hard size and time limit before it is parsed.

Why a browser page elsewhere cannot drive the server: its requests carry an Origin that
is not this server's (another site, or `null` for sandboxed frames, data: and file:
pages), which is refused; a body is parsed only when declared application/json, which a
cross-origin page can send only after a CORS preflight, never granted; and every API
request must carry the run's secret (X-Servolink-Secret, or ?secret= for the WebSocket
and the preview image), which the dashboard reads from its own page (a cross-origin
page cannot read it: same-origin policy, Host checked against DNS rebinding). Non-browser
clients (servolink tune) read it from GET /api/secret, refused to browsers.
"""
from __future__ import annotations

import asyncio
import hmac

import json
import math
import re
import secrets
from typing import Any

from aiohttp import web

from .address import is_loopback
from .replies import ApiError, json_reply

MAX_BODY = 64 * 1024
BODY_TIMEOUT = 10.0  # s to receive a request body
SECRET_HEADER = "X-Servolink-Secret"
SECRET_HINT = (f"the dashboard sends it; other clients read it from GET /api/secret and "
               f"send it as '{SECRET_HEADER}: SECRET' (or ?secret=SECRET for a WebSocket)")
# every reply: the page's address may hold the token (?token=T), so it is never sent on as
# a Referer, never framed; the page loads only its own script and style
CSP = ("default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' data:; "
       "connect-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'")
SECURITY_HEADERS = {"Referrer-Policy": "no-referrer", "X-Frame-Options": "DENY",
                    "X-Content-Type-Options": "nosniff", "Content-Security-Policy": CSP}
_HOST = re.compile(r"(?:\[(?P<v6>[0-9A-Fa-f:.]+)\]|(?P<name>[A-Za-z0-9.-]+))"
                   r"(?::(?P<port>[0-9]{1,5}))?")


def host_is_loopback(host_header: str) -> bool:
    """True when a Host header is exactly a loopback name or address, with an optional
    port: `127.0.0.1:8765`, `localhost`, `[::1]:9000`; not `127.0.0.1:8765@evil.example`."""
    match = _HOST.fullmatch(host_header)
    if match is None:
        return False
    return is_loopback(match["v6"] or match["name"])


def add_security_headers(response: web.StreamResponse, path: str) -> None:
    for key, value in SECURITY_HEADERS.items():
        response.headers.setdefault(key, value)
    if path == "/" or path.startswith("/api/") or response.status >= 400:
        response.headers["Cache-Control"] = "no-store"  # the page holds the run's secret


class Gate:
    """Authorizes requests for a server bound to `host` and counts them.

    The token is required when the host is not loopback, when one is given, or when
    require_token is True; without a given one, a random token is made."""

    def __init__(self, host: str, token: str | None = None,
                 require_token: bool | None = None):
        self.host = host
        if require_token is None:
            require_token = token is not None or not is_loopback(host)
        self.require_token = require_token
        self.token = (token or secrets.token_urlsafe(24)) if require_token else None
        self.secret = secrets.token_urlsafe(24)  # per run: the dashboard page holds it
        self.requests = 0
        self.refused = 0

    @web.middleware
    async def middleware(self, request: web.Request, handler: Any) -> web.StreamResponse:
        self.requests += 1
        try:
            self.authorize(request)
            return await handler(request)
        except ApiError as exc:
            self.refused += 1
            body = {"error": exc.error, "name": exc.name, "hint": exc.hint}
            response = json_reply(body, exc.status)
            if exc.status == 401:
                response.headers["WWW-Authenticate"] = 'Bearer realm="servolink"'
            return response
        except web.HTTPException as exc:  # aiohttp's own: 404 route, 405, 413 ...
            if exc.status < 400:
                raise
            self.refused += 1
            hints = {404: "see GET /api/model; the requests are listed in docs/tuning-api.md",
                     405: "see docs/tuning-api.md for the method of each request",
                     413: f"a request body is at most {MAX_BODY} bytes"}
            return json_reply({"error": exc.reason, "name": None,
                               "hint": hints.get(exc.status)}, exc.status)
        except (asyncio.CancelledError, ConnectionError):
            raise
        except Exception as exc:  # noqa: BLE001 - a bug here must still answer JSON
            # the type only: a message may hold a path of the installation
            return json_reply({"error": f"internal error: {type(exc).__name__}",
                               "name": None, "hint": "please report it"}, 500)

    def authorize(self, request: web.Request) -> None:
        if self.require_token:
            given = request.query.get("token")
            header = request.headers.get("Authorization", "")
            if header.startswith("Bearer "):
                given = header[7:].strip()
            if given is None:
                given = request.cookies.get("servolink_token")
            if given is None or not hmac.compare_digest(given.encode(), self.token.encode()):
                raise ApiError(401, "missing or wrong token", hint="send 'Authorization: "
                               "Bearer TOKEN' or '?token=TOKEN' (printed at start)")
        if is_loopback(self.host) and request.host:  # DNS rebinding: loopback names only
            if not host_is_loopback(request.host):
                raise ApiError(403, f"host '{request.host[:100]}' is not this server",
                               hint="connect to 127.0.0.1 or localhost")
        origin = request.headers.get("Origin")
        if origin is not None and origin != f"{request.scheme}://{request.host}":
            # another web site's page, or an opaque one (null: a sandboxed frame, data:,
            # file:) must not drive us
            raise ApiError(403, f"requests from the page at {origin[:100]} are refused",
                           hint="use the dashboard served by this server")
        path = request.path
        if path == "/api/secret":
            if origin is not None or any(k.lower().startswith("sec-fetch-")
                                         for k in request.headers):
                raise ApiError(403, "the secret is not given to a browser",
                               hint="the dashboard page holds it; GET /api/secret is for "
                                    "clients such as servolink tune")
        elif path.startswith("/api/"):
            given = request.headers.get(SECRET_HEADER)
            if given is None:
                given = request.query.get("secret")
            if given is None or not hmac.compare_digest(given.encode(),
                                                        self.secret.encode()):
                raise ApiError(403, f"missing or wrong secret ({SECRET_HEADER})",
                               hint=SECRET_HINT)


def _no_constants(text: str) -> Any:
    raise ValueError(f"{text} is not JSON")


def _finite(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"{text[:40]} is too large for a number")
    return value


async def read_body(request: web.Request, empty: Any = None) -> Any:
    """The request's JSON body, read at most MAX_BODY bytes (a chunked body has no
    Content-Length to refuse up front); NaN, infinities and overflowing numbers are
    refused. An empty body is `empty` when one is given, an error otherwise."""
    kind = request.headers.get("Content-Type", "").split(";")[0].strip().lower()
    if kind != "application/json":  # a cross-origin page cannot send it without a preflight
        raise ApiError(415, f"the body's Content-Type is '{kind[:60]}', not application/json",
                       hint="send 'Content-Type: application/json'")
    if request.content_length is not None and request.content_length > MAX_BODY:
        raise ApiError(413, f"the body has {request.content_length} bytes",
                       hint=f"at most {MAX_BODY} bytes")
    chunks, size = [], 0
    deadline = asyncio.get_running_loop().time() + BODY_TIMEOUT
    while True:
        try:
            chunk = await asyncio.wait_for(request.content.read(MAX_BODY + 1 - size),
                                           deadline - asyncio.get_running_loop().time())
        except asyncio.TimeoutError:
            raise ApiError(408, f"the body did not arrive within {BODY_TIMEOUT:g} s",
                           hint="send the whole body at once") from None
        if not chunk:
            break
        chunks.append(chunk)
        size += len(chunk)
        if size > MAX_BODY:
            raise ApiError(413, f"the body has more than {MAX_BODY} bytes",
                           hint=f"at most {MAX_BODY} bytes")
    data = b"".join(chunks)
    if not data.strip():
        if empty is not None:
            return empty
        raise ApiError(400, "the body is empty", hint="a JSON object")
    try:
        return json.loads(data.decode("utf-8"), parse_constant=_no_constants,
                          parse_float=_finite)
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        text = str(exc) if not isinstance(exc, RecursionError) else "nested too deeply"
        raise ApiError(400, f"the body is not JSON: {text[:200]}",
                       hint='a JSON object such as {"set": {"block.param": 1.5}}') from None
