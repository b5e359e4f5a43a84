"""Cameras shared by CameraSource and StereoCamera: device names, opening, settings read
back, and the capture thread that keeps only the latest frame (or pair).

A device is an index (0), a node (/dev/video0), a stable name (/dev/v4l/by-id/...,
/dev/v4l/by-path/...: a symlink to a node, resolved again at every (re)connection so a
replugged camera is found under its new node) or a video file. Every one goes through
cv2.VideoCapture; only the name and the backend differ: nodes and indices use the backend
asked for (CAP_V4L2 by default), a regular file always CAP_ANY (FFmpeg, the only backend
that reads files). A file does not block in grab() the way a camera waits for its next
exposure, so the capture thread paces a file at its own frame rate; that is the only other
difference.

The capture thread grabs every camera of the group, stamps each grab with
time.monotonic(), then retrieves (decodes) each: grab both, then retrieve both, so the two
exposures of a pair are as close as the driver allows and the skew is measured. It keeps
one slot, the latest frame set, overwritten by the next: a slow graph never sees a queue
of old frames, its latency stays one frame. When a grab fails (the camera dropped out, the
file ended) the group is lost: it is released and, with reconnection, reopened after a
backoff that grows by `factor` up to `max_s`.
"""
from __future__ import annotations

import glob
import os
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import cv2
from servolink.runtime.api.block import Block, EndOfRun
from servolink.runtime.api.params import Param
from servolink.runtime.api.text import counted

from . import _files_and_pixels as c

BACKENDS = {"v4l2": "CAP_V4L2", "any": "CAP_ANY"}


def list_devices() -> list[str]:
    """The video nodes and stable names that exist on this machine."""
    found = sorted(glob.glob("/dev/video*"), key=_node_order)
    for kind in ("by-id", "by-path"):
        found += sorted(glob.glob(f"/dev/v4l/{kind}/*"))
    return found


def _node_order(path: str) -> tuple:
    tail = path[len("/dev/video"):]
    return (0, int(tail)) if tail.isdigit() else (1, tail)


def devices_text() -> str:
    """A sentence for error hints: which cameras exist, or that none does."""
    found = list_devices()
    if not found:
        return ("no camera exists on this machine: no /dev/video* node and no "
                "/dev/v4l/by-id or /dev/v4l/by-path entry")
    shown = []
    for name in found:
        real = os.path.realpath(name)
        shown.append(name if real == name else f"{name} -> {real}")
    return "cameras present: " + ", ".join(shown)


@dataclass(frozen=True)
class Device:
    """A resolved device parameter."""

    given: Any  # as written in the graph
    target: Any  # what VideoCapture is given: an int index or a path
    is_file: bool  # a regular file (paced, CAP_ANY)

    @property
    def name(self) -> str:
        if isinstance(self.target, int):
            return f"camera index {self.target} (/dev/video{self.target})"
        if isinstance(self.given, str) and self.given != self.target:
            return f"'{self.given}'"
        return f"'{self.target}'"


def parse_device(value: Any) -> Device | str:
    """A Device, or the reason the value is not one (for a parameter error)."""
    if isinstance(value, bool):
        return f"{value!r} is not a device"
    if isinstance(value, int):
        return Device(value, value, False) if value >= 0 else f"index {value} is negative"
    if not isinstance(value, str) or not value.strip():
        return f"{value!r} is not a device"
    text = value.strip()
    if text.isdigit():
        return Device(value, int(text), False)
    full = c.resolve(text)
    return Device(value, full, False)


def _is_regular_file(path: str) -> bool:
    return os.path.isfile(path) and not path.startswith("/dev/")


def open_capture(device: Device, backend: str) -> tuple[cv2.VideoCapture | None, str, bool]:
    """(capture or None, the reason it failed, is a file). Never raises."""
    target = device.target
    if isinstance(target, str):
        if not os.path.exists(target):
            return None, "does not exist", False
        real = os.path.realpath(target)
        if os.path.isdir(real):
            return None, "is a folder", False
        is_file = _is_regular_file(real)
        api = cv2.CAP_ANY if is_file else getattr(cv2, BACKENDS[backend])
        capture = cv2.VideoCapture(real, api)
    else:
        is_file = False
        if os.path.isdir("/dev") and not os.path.exists(f"/dev/video{target}"):
            return None, f"/dev/video{target} does not exist", False
        capture = cv2.VideoCapture(target, getattr(cv2, BACKENDS[backend]))
    if not capture.isOpened():
        capture.release()
        return None, "OpenCV cannot open it", is_file
    return capture, "", is_file


def fourcc_text(code: float) -> str:
    value = int(code)
    if value <= 0:
        return "?"
    text = "".join(chr((value >> (8 * i)) & 0xFF) for i in range(4))
    return text if text.isprintable() else f"0x{value:08x}"


@dataclass
class Settings:
    """What a camera was asked for, and what it reports using."""

    width: int
    height: int
    fps: float
    fourcc: str
    mismatches: list[str] = field(default_factory=list)


def apply_settings(capture: cv2.VideoCapture, resolution, fps, fourcc) -> Settings:
    """Ask for the format, then read back what the camera uses; every difference from the
    request is listed in `mismatches` (the caller warns)."""
    if fourcc:
        capture.set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter_fourcc(*fourcc))
    if resolution is not None:
        capture.set(cv2.CAP_PROP_FRAME_WIDTH, int(resolution[0]))
        capture.set(cv2.CAP_PROP_FRAME_HEIGHT, int(resolution[1]))
    if fps:
        capture.set(cv2.CAP_PROP_FPS, float(fps))
    got = Settings(int(capture.get(cv2.CAP_PROP_FRAME_WIDTH)),
                   int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT)),
                   float(capture.get(cv2.CAP_PROP_FPS)),
                   fourcc_text(capture.get(cv2.CAP_PROP_FOURCC)))
    if resolution is not None and (got.width, got.height) != (int(resolution[0]),
                                                              int(resolution[1])):
        got.mismatches.append(f"resolution {int(resolution[0])}x{int(resolution[1])} "
                              f"asked, {got.width}x{got.height} given")
    if fps and not (got.fps > 0 and abs(got.fps - fps) <= 0.01 * fps):
        given = f"{got.fps:g}" if got.fps > 0 else "an unknown rate"
        got.mismatches.append(f"fps {fps:g} asked, {given} given")
    if fourcc and got.fourcc.upper() != fourcc.upper():
        got.mismatches.append(f"fourcc {fourcc} asked, {got.fourcc} given")
    return got


class OpenError(OSError):
    def __init__(self, index: int, device: Device, reason: str):
        super().__init__(f"{device.name} {reason}")
        self.index, self.device, self.reason = index, device, reason


@dataclass
class Latest:
    """The one slot: the newest frame set."""

    frames: list  # one BGR image per camera
    stamps: list  # time.monotonic() of each grab
    seq: int  # 1 for the first frame set of the run, +1 per set


class CaptureGroup:
    """One thread capturing one or more devices in lock step; see the module docstring.

    `open_group()` is called on the thread at every (re)connection and returns the list of
    open captures (or raises OSError with the reason); `lost_message` the last fault."""

    def __init__(self, label: str, devices: list[Device], backend: str, resolution, fps,
                 fourcc, reconnect: bool, backoff_s: float, backoff_factor: float,
                 backoff_max_s: float, on_settings=None):
        self.label = label
        self.devices = devices
        self.backend = backend
        self.request = (resolution, fps, fourcc)
        self.reconnect = reconnect
        self.backoff = (backoff_s, backoff_factor, backoff_max_s)
        self.on_settings = on_settings  # called with [Settings] at every connection
        self._cond = threading.Condition()
        self._latest: Latest | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.connected = False
        self.finished = False  # lost and not reconnecting: no frame will come again
        self.stats = self.empty_stats()
        self._captures: list = []

    @staticmethod
    def empty_stats() -> dict:
        return {"frames": 0, "losses": 0, "reconnects": 0, "reconnect_attempts": 0,
                "last_error": ""}

    # -- consumer side ---------------------------------------------------------------
    def latest(self) -> Latest | None:
        with self._cond:
            return self._latest

    def wait_newer(self, seq: int, timeout: float | None) -> Latest | None:
        """The latest frame set once its seq exceeds `seq`; None on timeout or when no
        frame will come again."""
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._cond:
            while self._latest is None or self._latest.seq <= seq:
                if self.finished or self._stop.is_set():
                    return None
                left = None if deadline is None else deadline - time.monotonic()
                if left is not None and left <= 0:
                    return None
                self._cond.wait(left)
            return self._latest

    # -- lifecycle ------------------------------------------------------------------
    def start(self, captures: list, paced_fps: float | None) -> None:
        """Run the thread on captures already opened (and checked) by the caller."""
        self._captures = captures
        self._paced = paced_fps
        self.connected = True
        self._thread = threading.Thread(target=self._run, name=f"camera {self.label}",
                                        daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        with self._cond:
            self._cond.notify_all()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        self._release()

    def _release(self) -> None:
        for capture in self._captures:
            capture.release()
        self._captures = []
        self.connected = False

    def open_all(self) -> tuple[list, float | None]:
        """Open every device and apply the settings; (captures, file pacing rate)."""
        captures, settings, paced = [], [], None
        try:
            for device in self.devices:
                capture, reason, is_file = open_capture(device, self.backend)
                if capture is None:
                    raise OpenError(len(captures), device, reason)
                captures.append(capture)
                got = apply_settings(capture, *self.request)
                settings.append(got)
                if is_file:
                    paced = got.fps if got.fps > 0 else (self.request[1] or 30.0)
        except OSError:
            for capture in captures:
                capture.release()
            raise
        if self.on_settings is not None:
            self.on_settings(settings)
        return captures, paced

    # -- the thread -----------------------------------------------------------------
    def _run(self) -> None:
        seq = 0
        next_due = time.monotonic()
        while not self._stop.is_set():
            if self._paced:
                wait = next_due - time.monotonic()
                if wait > 0 and self._stop.wait(wait):
                    break
                next_due = max(next_due + 1.0 / self._paced, time.monotonic() - 1.0)
            stamps, ok = [], True
            for capture in self._captures:
                ok = capture.grab()
                stamps.append(time.monotonic())
                if not ok:
                    break
            frames = []
            if ok:
                for capture in self._captures:
                    good, frame = capture.retrieve()
                    if not good or frame is None:
                        ok = False
                        break
                    frames.append(frame)
            if not ok:
                if not self._lost("no frame (the camera stopped sending, was unplugged or "
                                  "the stream ended)"):
                    break
                next_due = time.monotonic()
                continue
            seq += 1
            with self._cond:
                self._latest = Latest(frames, stamps, seq)
                self.stats["frames"] += 1
                self._cond.notify_all()
        self._release()

    def _lost(self, why: str) -> bool:
        """Release, then reconnect with backoff; False when the thread should end."""
        self._release()
        with self._cond:
            self.stats["losses"] += 1
            self.stats["last_error"] = why
            self._cond.notify_all()
        if not self.reconnect:
            with self._cond:
                self.finished = True
                self._cond.notify_all()
            return False
        delay, factor, most = self.backoff
        while not self._stop.wait(delay):
            self.stats["reconnect_attempts"] += 1
            try:
                captures, paced = self.open_all()
            except OSError as exc:
                self.stats["last_error"] = f"reconnecting: {exc}"
                delay = min(delay * factor, most)
                continue
            self._captures, self._paced = captures, paced
            self.connected = True
            self.stats["reconnects"] += 1
            return True
        return False


# -- the blocks' shared part ---------------------------------------------------------------


def device_param(doc: str) -> Param:
    """A camera: an index, a device node or stable name, or a video file's path."""
    return Param("union", options=(Param("int", min=0), Param("str")), doc=doc)


class CameraBlock(Block):
    """Shared parameters and behaviour of CameraSource and StereoCamera."""

    abstract = True
    resolution = Param("vector", None, length=2, integer=True, min=1,
                       doc="[W, H] asked of the camera, read back (default: the camera's)")
    fps = Param("float", None, min=0.001, units="Hz",
                doc="frame rate asked of the camera, read back (default: the camera's)")
    fourcc = Param("str", "MJPG", doc="pixel format asked (MJPG for USB webcams: the "
                                      "uncompressed formats do not fit two cameras on one "
                                      "USB 2 bus); \"\" leaves the camera's")
    backend = Param("choice", "v4l2", choices=("v4l2", "any"),
                    doc="OpenCV backend for devices: v4l2 (Linux) or any (OpenCV picks); "
                        "a video file always uses FFmpeg")
    stale_after_s = Param("float", 0.5, min=0, units="s",
                          doc="a frame older than this is stale (output stale = true)")
    on_lost = Param("choice", "hold", choices=("hold", "stop"),
                    doc="the camera drops out: hold (keep ticking on the last frame, stale "
                        "turns true, reconnect) or stop (end the run)")
    reconnect = Param("bool", True, doc="with on_lost: hold, reopen a lost camera")
    backoff_s = Param("float", 0.5, min=0.001, units="s", doc="first reconnection delay")
    backoff_factor = Param("float", 2.0, min=1, doc="each failed attempt multiplies the "
                                                    "delay by this")
    backoff_max_s = Param("float", 5.0, min=0.001, units="s", doc="longest delay")
    first_frame_timeout_s = Param("float", 5.0, min=0.001, units="s",
                                  doc="how long start waits for the first frame")

    device_params: tuple[str, ...] = ()

    def check(self):
        for name in self.device_params:
            parsed = parse_device(getattr(self, name))
            if isinstance(parsed, str):
                raise self.error(parsed, param=name, hint=_DEVICE_HINT)
        if self.fourcc and (len(self.fourcc) != 4 or not self.fourcc.isascii()):
            raise self.error(f"{self.fourcc!r} is not a four-character code", param="fourcc",
                             hint='accepted: "MJPG", "YUYV", ... or "" for the camera\'s')
        if self.backoff_max_s < self.backoff_s:
            raise self.error(f"{self.backoff_max_s:g} s is shorter than backoff_s "
                             f"{self.backoff_s:g} s", param="backoff_max_s")

    def _devices(self) -> list[tuple[str, Device]]:
        return [(name, parse_device(getattr(self, name))) for name in self.device_params]

    def _cannot_open(self, name: str, device: Device, reason: str):
        return self.error(f"cannot open camera {device.name}: {reason}", param=name,
                          hint=f"{devices_text()}; {_DEVICE_HINT}")

    # -- running ----------------------------------------------------------------------
    def start(self):
        """Open the devices (never at build time: `servolink check` does not touch them)."""
        self.close_group()
        self._last_stats = None
        devices = self._devices()
        self._reported: list | None = None
        group = CaptureGroup(self.path, [d for _, d in devices], self.backend,
                             self.resolution, self.fps, self.fourcc,
                             self.reconnect and self.on_lost == "hold", self.backoff_s,
                             self.backoff_factor, self.backoff_max_s,
                             on_settings=self._settings_read_back)
        try:
            captures, paced = group.open_all()
        except OpenError as exc:
            raise self._cannot_open(devices[exc.index][0], exc.device, exc.reason) from None
        self._group = group
        self._seen = 0
        self._ticks = self._stale_ticks = self._skipped = 0
        self._lost_reported = 0
        group.start(captures, paced)
        first = group.wait_newer(0, self.first_frame_timeout_s)
        if first is None:
            names = " and ".join(d.name for _, d in devices)
            self.close_group()
            raise self.error(f"{names} opened but sent no frame within "
                             f"{self.first_frame_timeout_s:g} s",
                             param="first_frame_timeout_s",
                             hint="another program may hold the camera, or it needs more "
                                  "light or USB bandwidth (MJPG); " + devices_text())
        shapes = [f.shape for f in first.frames]
        if len(set(shapes)) > 1:
            self.close_group()
            raise self.error("the cameras give different frame sizes: " + ", ".join(
                f"{n.replace('_device', '')} {c.shape_text(s[:2])}"
                for (n, _), s in zip(devices, shapes)), param="resolution",
                hint="set resolution: [W, H] that both cameras support")

    def _settings_read_back(self, settings: list[Settings]) -> None:
        used = [(s.width, s.height, s.fps, s.fourcc) for s in settings]
        if used == self._reported:
            return
        self._reported = used
        for (_name, device), got in zip(self._devices(), settings):
            what = f"{got.width}x{got.height} at " + \
                (f"{got.fps:g} fps" if got.fps > 0 else "an unknown frame rate") + \
                f", {got.fourcc}"
            if got.mismatches:
                self.warn(f"{device.name} does not use the settings asked: "
                          f"{'; '.join(got.mismatches)}; using {what}")
            else:
                c.notice(self, f"{device.name}: {what}")

    def _frames(self):
        """(Latest, stale, age_s) for this tick; raises EndOfRun with on_lost: stop."""
        group = self._group
        latest = group.latest()
        self._ticks += 1
        losses = group.stats["losses"]
        if losses > self._lost_reported:
            self._lost_reported = losses
            self.warn(f"camera lost ({group.stats['last_error']})" +
                      ("; ending the run (on_lost: stop)" if self.on_lost == "stop" else
                       "; holding the last frame" +
                       (", reconnecting" if self.reconnect else "")))
        if self.on_lost == "stop" and losses and latest.seq <= self._seen:
            raise EndOfRun
        if latest.seq > self._seen:
            self._skipped += latest.seq - self._seen - 1
            self._seen = latest.seq
        age = time.monotonic() - min(latest.stamps)
        stale = age > self.stale_after_s
        self._stale_ticks += stale
        return latest, stale, age

    # -- services for a pacer and for stats -------------------------------------------
    def wait_frame(self, timeout: float | None = None) -> bool:
        """Block until a frame (pair) newer than the one last output arrives; False on
        timeout or when the camera is gone for good. For an externally paced rate: a
        pacer calls it before each tick of the camera's rate."""
        group = getattr(self, "_group", None)
        return group is not None and group.wait_newer(self._seen, timeout) is not None

    def stats(self) -> dict:
        """Counters since start: frames captured, output (ticks), skipped (captured but
        never output: the graph was slower), stale_ticks, losses, reconnects,
        reconnect_attempts, connected, last_error."""
        group = getattr(self, "_group", None)
        base = dict(group.stats) if group is not None else \
            dict(getattr(self, "_last_stats", None) or CaptureGroup.empty_stats())
        base.update(ticks=getattr(self, "_ticks", 0), skipped=getattr(self, "_skipped", 0),
                    stale_ticks=getattr(self, "_stale_ticks", 0),
                    connected=bool(group and group.connected))
        return base

    def close_group(self) -> None:
        group = getattr(self, "_group", None)
        self._group = None
        if group is not None:
            group.close()
            self._last_stats = dict(group.stats)

    def stop(self):
        if getattr(self, "_group", None) is None:
            return
        s = self.stats()
        text = (f"{counted(s['frames'], 'frame')} captured, {counted(s['ticks'], 'tick')}, "
                f"{counted(s['skipped'], 'frame')} skipped (the graph was slower), "
                f"{counted(s['stale_ticks'], 'stale tick')}")
        if s["losses"]:
            text += (f"; lost {counted(s['losses'], 'time')}, reconnected "
                     f"{counted(s['reconnects'], 'time')} in "
                     f"{counted(s['reconnect_attempts'], 'attempt')}; last fault: "
                     f"{s['last_error']}")
        c.notice(self, text)
        self.close_group()


_DEVICE_HINT = ("accepted: an index (0), a node (/dev/video0), a stable name "
                "(/dev/v4l/by-id/usb-...-video-index0 or /dev/v4l/by-path/...) or a video "
                "file (tests, desktop runs)")
