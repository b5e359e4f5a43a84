"""The tuning API's streams: watch (WebSocket of signal values) and preview (MJPEG, or
one JPEG) of image signals.

The scheduler's Monitor only copies values and wakes a stream's event; this side turns
them into JSON or JPEG on the server's thread. A stream is checked (names, rate, a free
slot) before the upgrade, so a refusal is still an ordinary JSON reply. JPEG encoding
runs on its own small pool, once per frame however many clients show it.
"""
from __future__ import annotations

import asyncio
import concurrent.futures
import json
import time
from typing import Any

import numpy as np
from aiohttp import WSMsgType, web

from ..run.scheduler import Simulator
from .monitor import Monitor, Watch
from .names import Names
from .replies import ApiError, plain

MAX_WATCH_SIGNALS = 64
MAX_STREAMS = 32  # watch and preview clients at once
MAX_PREVIEW_FPS = 30.0
DEFAULT_PREVIEW_FPS = 10.0
JPEG_QUALITY = 80


class Streams:
    def __init__(self, sim: Simulator, monitor: Monitor, names: Names,
                 pool: concurrent.futures.Executor, encoder: concurrent.futures.Executor):
        self.sim = sim
        self.model = sim.model
        self.monitor = monitor
        self.names = names
        self.pool = pool
        self._encoder = encoder
        self._streams = 0
        self._closing = False
        self._websockets: set[web.WebSocketResponse] = set()
        self._wakers: set[asyncio.Event] = set()

    async def close(self) -> None:
        """End every stream: wake the waiting ones so they see the flag, close sockets."""
        self._closing = True
        for event in list(self._wakers):
            event.set()
        for ws in list(self._websockets):
            await ws.close(code=1001, message=b"server shutting down")

    # -- watch (WebSocket) --------------------------------------------------------
    def _stream_slot(self) -> None:
        if self._streams >= MAX_STREAMS:
            raise ApiError(429, f"{MAX_STREAMS} streams are open already",
                           hint="close a watch or preview first")

    async def watch(self, request: web.Request) -> web.StreamResponse:
        text = request.query.get("signals", "")
        names = [n.strip() for n in text.split(",") if n.strip()]
        if not names:
            raise ApiError(400, "no signals to watch", name="signals",
                           hint="?signals=block.port,block.port&rate_hz=10")
        if len(names) > MAX_WATCH_SIGNALS:
            raise ApiError(400, f"{len(names)} signals", name="signals",
                           hint=f"at most {MAX_WATCH_SIGNALS} per watch")
        for name in names:
            if self.names.signal(name).kind == "image":
                raise ApiError(422, f"'{name}' is an image", name=name,
                               hint="watch numeric signals; images: /api/preview")
        rate_hz = self._number(request, "rate_hz", 10.0, 1e-3, 1e6)
        every = max(1, round(1.0 / (rate_hz * float(self.model.base_period))))
        self._stream_slot()
        ws = web.WebSocketResponse(heartbeat=30.0, max_msg_size=4096)
        await ws.prepare(request)
        loop = asyncio.get_running_loop()
        event = asyncio.Event()
        self._wakers.add(event)
        self._websockets.add(ws)
        slots = [self.model.slot_of[n] for n in names]
        watch = Watch(names, slots, every, lambda: loop.call_soon_threadsafe(event.set),
                      interval=1.0 / rate_hz)
        self.monitor.add_watch(watch)
        self._streams += 1
        period = self.model.base_period

        async def send() -> None:
            while not ws.closed and not self._closing:
                await event.wait()
                event.clear()
                watch.pending = False  # before draining: a later entry wakes us again
                while watch.queue:
                    k, values = watch.queue.popleft()
                    message = {"tick": k, "t": k * period.numerator / period.denominator,
                               "values": {n: plain(v) for n, v in zip(names, values)}}
                    await ws.send_str(json.dumps(message, allow_nan=False))

        sender = asyncio.ensure_future(send())
        try:
            async for message in ws:  # the client only closes; anything else is ignored
                if message.type == WSMsgType.ERROR:
                    break
        finally:
            sender.cancel()
            self.monitor.remove_watch(watch)
            self._streams -= 1
            self._wakers.discard(event)
            self._websockets.discard(ws)
        return ws

    def _number(self, request: web.Request, key: str, default: float, low: float,
                high: float) -> float:
        text = request.query.get(key)
        if text is None:
            return default
        try:
            value = float(text)
        except ValueError:
            raise ApiError(422, f"{key}={text[:40]!r} is not a number", name=key,
                           hint=f"a number in ({low:g}, {high:g}]") from None
        if not (low <= value <= high):
            raise ApiError(422, f"{key}={value:g} is out of range", name=key,
                           hint=f"a number in [{low:g}, {high:g}]")
        return value

    # -- preview ------------------------------------------------------------------
    def _image_signal(self, request: web.Request) -> tuple[str, int]:
        images = [s.name for s in self.names.signals.values() if s.kind == "image"]
        default = "overlay.image" if "overlay.image" in images else (images or [None])[0]
        name = request.query.get("signal", default)
        if name is None:
            raise ApiError(404, "this model has no image signal", name="signal")
        if self.names.signal(name).kind != "image":
            raise ApiError(422, f"'{name}' is not an image", name=name,
                           hint="one of " + ", ".join(images[:12]))
        return name, self.model.slot_of[name]

    def _encode(self, image: np.ndarray) -> bytes:
        import cv2
        if image.dtype == bool:
            image = image.astype(np.uint8) * 255
        elif image.dtype != np.uint8:
            image = np.clip(image * (255.0 if image.dtype.kind == "f" else 1.0), 0, 255
                            ).astype(np.uint8)
        ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
        if not ok:
            raise ValueError("cv2.imencode failed")
        return data.tobytes()

    async def _jpeg(self, source: Any, seq: int, image: np.ndarray) -> bytes:
        cached = source.encoded
        if cached is None or cached[0] != seq:
            future = asyncio.get_running_loop().run_in_executor(self._encoder, self._encode,
                                                                image)
            source.encoded = cached = (seq, asyncio.ensure_future(future))
        return await asyncio.shield(cached[1])

    async def preview(self, request: web.Request) -> web.StreamResponse:
        name, slot = self._image_signal(request)
        fps = self._number(request, "fps", DEFAULT_PREVIEW_FPS, 0.01, MAX_PREVIEW_FPS)
        self._stream_slot()
        response = web.StreamResponse(headers={
            "Content-Type": "multipart/x-mixed-replace; boundary=frame",
            "Cache-Control": "no-cache, no-store"})
        await response.prepare(request)
        loop = asyncio.get_running_loop()
        event = asyncio.Event()
        self._wakers.add(event)

        def wake() -> None:
            loop.call_soon_threadsafe(event.set)

        source = self.monitor.add_preview(name, slot, fps, wake)
        self._streams += 1
        interval = 1.0 / fps
        sent_seq, due = 0, 0.0
        try:
            while not self._closing:
                await event.wait()
                event.clear()
                now = time.monotonic()
                if now < due - 0.25 * interval:  # this client asked for fewer frames
                    await asyncio.sleep(due - 0.25 * interval - now)
                frame = source.frame
                if frame is None or frame[0] == sent_seq or self._closing:
                    continue
                seq, tick, image = frame
                data = await self._jpeg(source, seq, image)
                await response.write(b"--frame\r\nContent-Type: image/jpeg\r\nContent-Length: "
                                     + str(len(data)).encode() + b"\r\nX-Tick: "
                                     + str(tick).encode() + b"\r\n\r\n" + data + b"\r\n")
                sent_seq = seq
                due = max(due + interval, time.monotonic() + 0.75 * interval)
        except (ConnectionResetError, ConnectionError, asyncio.CancelledError):
            pass
        finally:
            self.monitor.remove_preview(source, fps, wake)
            self._streams -= 1
            self._wakers.discard(event)
        return response

    def _snapshot(self, slot: int) -> tuple[int, Any]:
        with self.sim.tick_lock:
            value = self.sim.slots[slot]
            tick = self.sim.next_tick - 1
            return tick, value.copy() if isinstance(value, np.ndarray) else None

    async def preview_jpg(self, request: web.Request) -> web.Response:
        name, slot = self._image_signal(request)
        loop = asyncio.get_running_loop()
        tick, image = await loop.run_in_executor(self.pool, self._snapshot, slot)
        if image is None:
            raise ApiError(409, f"'{name}' has no image yet", name=name,
                           hint="it has one once its block has run; start or step the run")
        data = await loop.run_in_executor(self._encoder, self._encode, image)
        return web.Response(body=data, content_type="image/jpeg",
                            headers={"X-Tick": str(tick), "Cache-Control": "no-cache"})
