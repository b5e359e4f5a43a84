"""Recorded signals to MCAP (--log FILE.mcap), the log format Foxglove opens.

One channel per signal, its topic the signal's name ('/localize.xyz'), JSON messages
with a JSON-Schema schema. Images (uint8 or uint16 arrays of a signal of kind image) go
as foxglove.CompressedImage, JPEG; every other signal as {"timestamp", "value"} in a
schema titled with the signal's name whose value carries its units (from the producing
block's Out declaration), also kept in the channel's metadata. Each message's log time
is the signal's model time in nanoseconds (the run starts at 0). Needs the `mcap`
package: pip install -e '.[mcap]'.
"""
from __future__ import annotations

import base64
import json
import math
from typing import Any

import numpy as np

from ..api.errors import GraphError

COMPRESSED_IMAGE = "foxglove.CompressedImage"
_TIMESTAMP = {"type": "object", "title": "time",
              "properties": {"sec": {"type": "integer", "minimum": 0},
                             "nsec": {"type": "integer", "minimum": 0,
                                      "maximum": 999_999_999}}}
_IMAGE_SCHEMA = {  # foxglove's own JSON schema for CompressedImage
    "title": COMPRESSED_IMAGE, "type": "object",
    "properties": {"timestamp": _TIMESTAMP, "frame_id": {"type": "string"},
                   "data": {"type": "string", "contentEncoding": "base64"},
                   "format": {"type": "string"}}}
JPEG_QUALITY = 90


def require_mcap() -> None:
    """Before a run that logs to .mcap: the package is there (not found at the end)."""
    try:
        import mcap.writer  # noqa: F401
    except ImportError:
        raise GraphError("--log FILE.mcap needs the mcap package",
                         hint="pip install -e '.[mcap]'") from None


def signal_descriptions(model: Any) -> dict[str, dict[str, str]]:
    """name -> {"kind", "units"} of every watchable signal; units from the Out port."""
    described = {}
    for s in model.watchable_signals():
        port_name = s.name.rpartition(".")[2]
        cb = model.by_path.get(s.producer)
        ports = cb.block.output_ports() if cb is not None else ()
        units = next((p.units for p in ports if p.name == port_name), "")
        described[s.name] = {"kind": s.kind, "units": units}
    return described


def nanoseconds(t: float) -> int:
    return int(round(float(t) * 1e9))


def _stamp(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _plain(value: Any) -> Any:
    """JSON-ready: numpy to lists and numbers; NaN and infinities (not JSON) to null."""
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if value is None or isinstance(value, str):
        return value
    raise TypeError(f"{type(value).__name__} cannot go into a JSON message")


def _jpeg(image: np.ndarray) -> bytes:
    import cv2
    if image.dtype == np.uint16:
        image = (image >> 8).astype(np.uint8)
    ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
    if not ok:
        raise ValueError("cv2.imencode failed")
    return data.tobytes()


def _value_schema(name: str, units: str) -> dict:
    value: dict[str, Any] = {"description": f"[{units}]" if units else "units not declared"}
    return {"title": name, "type": "object",
            "properties": {"timestamp": _TIMESTAMP, "value": value}}


def write_mcap(handle: Any, recorded: dict[str, tuple[Any, list[Any]]],
               signals: dict[str, dict[str, str]] | None = None) -> None:
    """Write `recorded` (name -> (times in s, values)) as MCAP to the binary `handle`.
    `signals` gives each name's kind and units (signal_descriptions); an unknown name is a
    numeric signal without units."""
    require_mcap()
    from mcap.writer import Writer
    signals = signals or {}
    writer = Writer(handle)
    writer.start(profile="", library="servolink")
    image_schema = None
    for name, (times, values) in recorded.items():
        info = signals.get(name, {})
        units = info.get("units", "")
        is_image = info.get("kind") == "image"
        if is_image:
            if image_schema is None:
                image_schema = writer.register_schema(
                    COMPRESSED_IMAGE, "jsonschema", json.dumps(_IMAGE_SCHEMA).encode())
            schema = image_schema
        else:
            schema = writer.register_schema(name, "jsonschema",
                                            json.dumps(_value_schema(name, units)).encode())
        channel = writer.register_channel("/" + name, "json", schema,
                                          metadata={"units": units,
                                                    "kind": info.get("kind", "")})
        for sequence, (t, value) in enumerate(zip(times, values)):
            ns = nanoseconds(t)
            if is_image:
                if not isinstance(value, np.ndarray):
                    continue  # before its block first ran
                message = {"timestamp": _stamp(ns), "frame_id": name, "format": "jpeg",
                           "data": base64.b64encode(_jpeg(value)).decode("ascii")}
            else:
                message = {"timestamp": _stamp(ns), "value": _plain(value)}
            writer.add_message(channel, log_time=ns, publish_time=ns, sequence=sequence,
                               data=json.dumps(message, allow_nan=False).encode())
    writer.finish()
