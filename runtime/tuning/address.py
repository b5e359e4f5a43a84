"""The tuning server's address: `--tune [HOST:]PORT` and what counts as loopback. No
aiohttp here, so the command line and install-service can read an address without the
tune extra."""
from __future__ import annotations

import ipaddress

from ..api.errors import GraphError

DEFAULT_HOST = "127.0.0.1"


def parse_tune(text: str) -> tuple[str, int]:
    """--tune [HOST:]PORT -> (host, port); the host defaults to 127.0.0.1."""
    host, sep, port_text = text.rpartition(":")
    if not sep:
        host, port_text = DEFAULT_HOST, text
    host = host.strip("[]") or DEFAULT_HOST
    try:
        port = int(port_text)
    except ValueError:
        port = -1
    if not 0 <= port <= 65535:
        raise GraphError(f"--tune {text}: '{port_text}' is not a port",
                         hint="[HOST:]PORT, for example --tune 8765 or --tune 0.0.0.0:8765")
    return host, port


def is_loopback(host: str) -> bool:
    if host in ("localhost", "localhost."):
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False
