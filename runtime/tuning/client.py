"""`servolink tune URL list | get NAME | set NAME=VALUE ... | watch NAME`: the CLI client.

Requests use only the standard library (urllib, json), so the client installs nothing;
`watch` streams over the server's WebSocket and needs aiohttp (the `tune` extra). Every
refusal from the server is printed as `error: message; hint` with exit status 2 (the CLI
turns the GraphError raised here into that), as is a server that cannot be reached.

The server wants its per-run secret on every API request (docs/tuning-api.md, Security):
this client is not a browser, so it reads it once from GET /api/secret (which the server
refuses to browsers; the token, when the server has one, still goes first) and sends it
as X-Servolink-Secret. A server that has no /api/secret (404) gets no secret.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import urllib.parse
from typing import Any, TextIO

from ..api.errors import GraphError, suggest
from ..build.changes import parse_assignments
from . import INSTALL_HINT

TIMEOUT_S = 10.0


class Client:
    """The tuning API over HTTP (docs/tuning-api.md)."""

    def __init__(self, url: str, token: str | None = None, timeout: float = TIMEOUT_S):
        parts = urllib.parse.urlsplit(url if "://" in url else "http://" + url)
        if parts.scheme not in ("http", "https") or not parts.netloc:
            raise GraphError(f"'{url}' is not a tuning server's address",
                             hint="for example http://127.0.0.1:8765")
        query = urllib.parse.parse_qs(parts.query)
        self.token = token or (query.get("token") or [None])[0]  # a URL printed at start
        self.base = urllib.parse.urlunsplit((parts.scheme, parts.netloc,
                                             parts.path.rstrip("/"), "", ""))
        self.timeout = timeout
        self.secret: str | None = None  # read from GET /api/secret at the first request
        self._status: int | None = None  # of the last refusal

    def _secret(self) -> str:
        if self.secret is None:
            try:
                self.secret = str(self.request("GET", "/api/secret", secret=False)["secret"])
            except GraphError:
                if self._status != 404:
                    raise
                self.secret = ""  # an older server: no secret
            except (KeyError, TypeError):
                raise GraphError(f"{self.base}/api/secret did not give a secret",
                                 hint="is this a servolink tuning server?") from None
        return self.secret

    # -- HTTP ---------------------------------------------------------------------------
    def request(self, method: str, path: str, body: Any = None,
                query: dict[str, str] | None = None, secret: bool = True) -> Any:
        import urllib.error  # here, not at the top: the CLI imports this module to parse
        import urllib.request

        url = self.base + path + ("?" + urllib.parse.urlencode(query) if query else "")
        data = None if body is None else json.dumps(body).encode("utf-8")
        req = urllib.request.Request(url, data=data, method=method)
        req.add_header("Accept", "application/json")
        if data is not None:
            req.add_header("Content-Type", "application/json")
        if self.token:
            req.add_header("Authorization", f"Bearer {self.token}")
        if secret and self._secret():
            req.add_header("X-Servolink-Secret", self.secret)
        try:
            with urllib.request.urlopen(req, timeout=self.timeout) as reply:
                raw = reply.read()
        except urllib.error.HTTPError as exc:
            raise self._refusal(exc) from None
        except urllib.error.URLError as exc:
            raise self._unreachable(exc.reason) from None
        except (TimeoutError, ConnectionError) as exc:
            raise self._unreachable(exc) from None
        try:
            return json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError):
            raise GraphError(f"{self.base}{path} did not answer with JSON",
                             hint="is this a servolink tuning server?") from None

    def _refusal(self, exc) -> GraphError:
        self._status = exc.code
        try:
            reply = json.loads(exc.read().decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError, OSError):
            reply = None
        if isinstance(reply, dict) and "error" in reply:
            hint = reply.get("hint")
            if exc.code == 401 and not self.token:
                hint = (hint + "; " if hint else "") + \
                    "give the token printed at the server's start: --token T or SERVOLINK_TOKEN"
            return GraphError(str(reply["error"]), hint=str(hint) if hint else None)
        return GraphError(f"the server answered {exc.code} {exc.reason}",
                          hint="is this a servolink tuning server?")

    def _unreachable(self, reason: Any) -> GraphError:
        text = getattr(reason, "strerror", None) or str(reason)
        if isinstance(reason, ConnectionRefusedError) or "refused" in text.lower():
            text = "connection refused"
        return GraphError(f"cannot reach the tuning server at {self.base}: {text}",
                          hint="start it with 'servolink run GRAPH --tune PORT' and check "
                               "the address")

    # -- the API ------------------------------------------------------------------------
    def model(self) -> dict:
        return self.request("GET", "/api/model")

    def get(self, names: list[str] | None = None) -> dict:
        query = {"names": ",".join(names)} if names else None
        return self.request("GET", "/api/params", query=query)

    def set(self, values: dict[str, Any]) -> dict:
        return self.request("POST", "/api/params", {"set": values})

    def watch_url(self, names: list[str], rate_hz: float) -> str:
        scheme = "wss" if self.base.startswith("https") else "ws"
        query = {"signals": ",".join(names), "rate_hz": f"{rate_hz:g}"}
        if self.token:
            query["token"] = self.token
        return scheme + self.base[self.base.index(":"):] + "/api/watch?" + \
            urllib.parse.urlencode(query)


# -- output ---------------------------------------------------------------------------
def show(value: Any) -> str:
    """A value as compact JSON-like text: [120, 255], 0.05, "text", null."""
    if isinstance(value, list):
        return "[" + ", ".join(show(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {show(v)}" for k, v in value.items()) + "}"
    return json.dumps(value, ensure_ascii=False)


def _range(param: dict) -> str:
    if param.get("choices"):
        return " | ".join(str(c) for c in param["choices"])
    lo, hi = param.get("min"), param.get("max")
    if lo is None and hi is None:
        return ""
    return f"[{'-inf' if lo is None else show(lo)}, {'inf' if hi is None else show(hi)}]"


def table_rows(model: dict) -> list[tuple[str, str, str, str]]:
    """(name, value, range or choices, units) of every tunable parameter."""
    rows = []
    for entry in model.get("workspace", []):
        if entry.get("tunable", True):
            used = entry.get("used_by") or []
            rows.append((entry["name"], show(entry.get("value")), "",
                         f"workspace, {len(used)} use{'s' if len(used) != 1 else ''}"
                         if used else "workspace"))
    for block in model.get("blocks", []):
        for param in block.get("params", []):
            if param.get("tunable"):
                rows.append((param.get("full_name") or f"{block['path']}.{param['name']}",
                             show(param.get("value")), _range(param), param.get("units", "")))
    return rows


def print_table(rows: list[tuple[str, ...]], out: TextIO) -> None:
    header = ("NAME", "VALUE", "RANGE / CHOICES", "UNITS")
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    for row in [header, *rows]:
        print("  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip(), file=out)


# -- commands ---------------------------------------------------------------------------
def cmd_list(client: Client, out: TextIO) -> int:
    model = client.model()
    rows = table_rows(model)
    print(f"{model.get('name', '?')} ({model.get('state', '?')}, tick {model.get('tick', '?')}"
          f", version {model.get('version', '?')}): {len(rows)} tunable parameters", file=out)
    print_table(rows, out)
    return 0


def cmd_get(client: Client, names: list[str], out: TextIO) -> int:
    values = client.get(names).get("values", {})
    for name in names:
        if name not in values:
            raise GraphError(f"the server did not return '{name}'",
                             hint=suggest(name, values, "one of the parameters"))
        print(show(values[name]) if len(names) == 1 else f"{name} = {show(values[name])}",
              file=out)
    return 0


def cmd_set(client: Client, items: list[str], out: TextIO) -> int:
    values = parse_assignments(items, option="set")
    reply = client.set(values)
    print(f"applied at tick {reply.get('tick')} (version {reply.get('version')})", file=out)
    return 0


def cmd_watch(client: Client, names: list[str], rate_hz: float, count: int | None,
              out: TextIO) -> int:
    try:
        import asyncio

        import aiohttp
    except ImportError:
        raise GraphError("watch needs aiohttp (the WebSocket client)", hint=INSTALL_HINT) \
            from None
    if not rate_hz > 0:
        raise GraphError(f"--rate {rate_hz} is not a rate", hint="a number of Hz > 0, e.g. 2")
    if count is not None and count < 1:
        raise GraphError(f"--count {count} is not a number of messages", hint="1 or more")
    known = [s["name"] for s in client.model().get("signals", [])]
    for name in names:
        if name not in known:
            raise GraphError(f"no signal '{name}' to watch",
                             hint=suggest(name, known, "one of the signals"))

    async def stream() -> int:
        headers = {"Authorization": f"Bearer {client.token}"} if client.token else {}
        if client._secret():
            headers["X-Servolink-Secret"] = client.secret
        seen = 0
        timeout = aiohttp.ClientTimeout(total=None, connect=client.timeout)
        async with aiohttp.ClientSession(timeout=timeout) as session:
            try:
                ws = await session.ws_connect(client.watch_url(names, rate_hz),
                                              headers=headers, heartbeat=30)
            except aiohttp.WSServerHandshakeError as exc:
                raise GraphError(f"the server refused to stream: {exc.status} {exc.message}",
                                 hint="check the signal names and the token") from None
            except (aiohttp.ClientConnectionError, OSError) as exc:
                raise client._unreachable(exc) from None
            print("\t".join(["tick", "t"] + names), file=out, flush=True)
            async with ws:
                async for msg in ws:
                    if msg.type != aiohttp.WSMsgType.TEXT:
                        break
                    data = json.loads(msg.data)
                    if "error" in data:
                        raise GraphError(str(data["error"]), hint=data.get("hint"))
                    values = data.get("values", {})
                    t = data.get("t")
                    print("\t".join([str(data.get("tick")),
                                     f"{t:.6g}" if isinstance(t, (int, float)) else str(t)]
                                    + [show(values.get(n)) for n in names]),
                          file=out, flush=True)
                    seen += 1
                    if count is not None and seen >= count:
                        return 0
        print("the server closed the stream (the run ended?)", file=sys.stderr)
        return 0

    return asyncio.run(stream())


def add_parser(sub, func) -> None:
    """The `tune` subcommand of the servolink CLI; `func(args)` runs it."""
    tune = sub.add_parser("tune", help="talk to a running graph's tuning server "
                                       "(servolink run GRAPH --tune PORT)")
    tune.add_argument("url", help="the server, e.g. http://127.0.0.1:8765")
    tune.add_argument("--token", help="the server's token (default: $SERVOLINK_TOKEN)")
    actions = tune.add_subparsers(dest="action", required=True)

    def action(name: str, help_text: str):
        p = actions.add_parser(name, help=help_text)
        p.add_argument("--token", default=argparse.SUPPRESS, help=argparse.SUPPRESS)
        return p

    action("list", "the tunable parameters: value, range or choices, units")
    get = action("get", "print parameter values")
    get.add_argument("names", nargs="+", metavar="NAME")
    setp = action("set", "set parameters, all in one step")
    setp.add_argument("items", nargs="+", metavar="NAME=VALUE",
                      help="as with run --set: pid.P=2.5 'detect_left.sat=[120, 255]'")
    watch = action("watch", "stream signals (needs aiohttp)")
    watch.add_argument("names", nargs="+", metavar="NAME", help="signals, block.port")
    watch.add_argument("--rate", type=float, default=2.0, metavar="HZ",
                       help="messages a second (default 2)")
    watch.add_argument("--count", type=int, metavar="N", help="stop after N messages")
    tune.set_defaults(func=func)


def run(args, out: TextIO | None = None) -> int:
    out = out or sys.stdout
    client = Client(args.url, args.token or os.environ.get("SERVOLINK_TOKEN") or None)
    if args.action == "list":
        return cmd_list(client, out)
    if args.action == "get":
        return cmd_get(client, args.names, out)
    if args.action == "set":
        return cmd_set(client, args.items, out)
    return cmd_watch(client, args.names, args.rate, args.count, out)
