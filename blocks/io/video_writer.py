import os
import tempfile

import cv2
import numpy as np
from servolink.runtime.api.block import Block, In
from servolink.runtime.api.params import Param
from servolink.runtime.api.text import counted

from . import _files_and_pixels as c
from .background import BackgroundWriter

# Default codec (fourcc) per container; all available in opencv-python-headless's FFmpeg.
DEFAULT_CODECS = {".mp4": "mp4v", ".m4v": "mp4v", ".mov": "mp4v", ".avi": "MJPG",
                  ".mkv": "FFV1"}
CANDIDATES = ("mp4v", "MJPG", "XVID", "FFV1", "avc1", "H264", "VP80", "VP90")
_probed: dict[tuple[str, str], bool] = {}


def codec_works(ext: str, fourcc: str) -> bool:
    """Whether this OpenCV build writes `fourcc` into a `ext` file (probed once)."""
    key = (ext, fourcc)
    if key not in _probed:
        with tempfile.TemporaryDirectory() as folder:
            name = os.path.join(folder, "probe" + ext)
            writer = cv2.VideoWriter(name, cv2.VideoWriter_fourcc(*fourcc), 10.0, (16, 16))
            ok = writer.isOpened()
            if ok:
                writer.write(np.zeros((16, 16, 3), np.uint8))
            writer.release()
            _probed[key] = ok and os.path.getsize(name) > 0
    return _probed[key]


class VideoWriter(Block):
    """Write the input frames to a video file (.mp4, .avi, .mkv, .mov), one per sample hit.

    The file opens on the first frame, which sets the frame size; a frame of another size
    later is an error (resize first, or write images with ImageWriter). Gray (H x W) frames
    are written as BGR, bool masks as 0/255, float images in [0, 1] scaled to 0..255.
    Odd widths or heights are padded with one black column or row at the right or
    bottom, with a warning (this OpenCV's encoders would silently crop them). Parent
    folders are created. Frames go to a hidden `.NAME.partial.EXT` file beside
    `file`, which stop() releases and renames to `file`: stop() runs at the end of every
    run, also one that fails, so the frames written until the failure are kept, and an
    older `file` is replaced only by a complete file. A run that writes no frame leaves no
    file. A second `Simulator.run()` that continues the same run writes `NAME_part2.EXT`
    (a finished video cannot be appended to).

    codec is a FourCC; by default mp4v for .mp4/.m4v/.mov (MPEG-4 part 2; H.264 `avc1` is
    usually not available in opencv-python-headless), MJPG for .avi and FFV1 (lossless)
    for .mkv. The build probes the codec in a scratch folder: if the default mp4v cannot
    write here the block falls back to MJPG in an .avi beside `file`, with a warning naming
    the file; a codec given explicitly that cannot write is an error listing those that can.

    The video is `file` (the name `path` is taken by the block's own path).

        record: {type: VideoWriter, params: {file: out/run1.mp4}}
    """

    inputs = (In("frame", "image", doc="BGR uint8 H x W x 3 (or gray H x W)"),)
    file = Param("str", doc="the video file to write (.mp4, .avi, .mkv, .mov, .m4v)")
    fps = Param("float", None, min=0, strict_min=True, units="1/s",
                doc="frame rate stored in the file (default: 1 / Ts, so the video plays "
                    "in simulated time)")
    codec = Param("str", None, doc="FourCC such as mp4v, MJPG, XVID, FFV1 "
                                   "(default: by extension)")

    def check(self):
        ext = os.path.splitext(self.file)[1].lower()
        if ext not in DEFAULT_CODECS:
            raise self.error(f"'{self.file}' has no video extension", param="file",
                             hint="accepted: a file name ending in "
                                  + ", ".join(DEFAULT_CODECS))
        if self.codec is not None and len(self.codec) != 4:
            raise self.error(f"{self.codec!r} is not a FourCC (4 characters)", param="codec",
                             hint="accepted: mp4v, MJPG, XVID, FFV1 ... (pad with spaces, "
                                  "'png ')")

    def configure(self):
        self._path = c.resolve(self.file)
        if os.path.isdir(self._path):
            raise self.error(f"'{self.file}' is a folder", param="file",
                             hint="give a file name such as out/run.mp4")
        parent = os.path.dirname(self._path)
        probe_parent = parent
        while not os.path.exists(probe_parent):
            probe_parent = os.path.dirname(probe_parent)
        if not os.path.isdir(probe_parent):
            raise self.error(f"cannot create the folder {parent}: {probe_parent} is a file",
                             param="file", hint="give a path under a folder")
        if self.fps is None:
            if self.Ts <= 0:
                raise self.error("the writer runs at a constant rate, so there is no "
                                 "1 / Ts", param="fps",
                                 hint="give fps, or feed it from a periodic block")
            self._fps = 1.0 / self.Ts
        else:
            self._fps = self.fps
        ext = os.path.splitext(self._path)[1].lower()
        fourcc = self.codec or DEFAULT_CODECS[ext]
        if not codec_works(ext, fourcc):
            if self.codec is None and ext != ".avi" and codec_works(".avi", "MJPG"):
                fallback = os.path.splitext(self._path)[0] + ".avi"
                c.warn(self, f"this OpenCV cannot write {fourcc} into {ext}; writing MJPG "
                             f"into {fallback} instead")
                self._path, ext, fourcc = fallback, ".avi", "MJPG"
            else:
                working = [f for f in CANDIDATES if codec_works(ext, f)]
                raise self.error(f"this OpenCV cannot write codec {fourcc!r} into a {ext} "
                                 "file", param="codec",
                                 hint=("accepted here for " + ext + ": " + ", ".join(working))
                                 if working else f"no codec writes {ext} here; try .avi "
                                                 "with MJPG")
        self._fourcc = fourcc
        self._writer = None
        self._parts = 0

    def start(self):
        self._close()
        self._parts = 0

    def _target(self):
        if self._parts == 0:
            return self._path
        stem, ext = os.path.splitext(self._path)
        return f"{stem}_part{self._parts + 1}{ext}"

    def _open(self, frame):
        self._final = self._target()
        folder, name = os.path.split(self._final)
        stem, ext = os.path.splitext(name)
        try:
            os.makedirs(folder, exist_ok=True)
        except OSError as exc:
            raise self.error(f"cannot create the folder {folder}: {exc.strerror}",
                             param="file", hint="give a path in a writable folder") from None
        self._partial = os.path.join(folder, f".{stem}.partial{ext}")
        height, width = frame.shape[:2]
        # OpenCV's FFmpeg writer silently crops odd sizes to even: pad instead, keep pixels.
        self._pad = (height % 2, width % 2)
        if self._pad != (0, 0):
            c.warn(self, f"frames are {width}x{height}; the encoders need even sizes, so "
                         f"{self._final} is padded with black to {width + self._pad[1]}x"
                         f"{height + self._pad[0]} (bottom/right)")
            height, width = height + self._pad[0], width + self._pad[1]
        writer = cv2.VideoWriter(self._partial, cv2.VideoWriter_fourcc(*self._fourcc),
                                 self._fps, (width, height), True)
        if not writer.isOpened():
            raise self.error(f"cannot open {self._partial} for writing ({self._fourcc}, "
                             f"{width}x{height}, {self._fps:g} fps)", param="file",
                             hint="check that the folder is writable and the codec suits "
                                  "the container")
        if self._parts:
            c.notice(self, f"the run continues after a stop: writing {self._final}")
        self._writer = writer
        self._size = frame.shape[:2]
        self._frames = 0
        self._background = BackgroundWriter(self.path)

    def output(self, frame):
        image = c.to_uint8(self, frame, "frame")
        if image.dtype != np.uint8:
            raise self.error(f"input 'frame' has pixel type {image.dtype}",
                             hint="accepted: uint8 (or bool, or float in [0, 1]); a video "
                                  "stores 8 bits per channel")
        if image.ndim == 2:
            image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
        elif image.shape[2] == 4:
            image = cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
        if self._writer is None:
            self._open(image)
        elif image.shape[:2] != self._size:
            raise self.error(f"frame size changed from {c.shape_text(self._size)} to "
                             f"{c.shape_text(image.shape[:2])} at t = {self.time:g} s, after "
                             f"{counted(self._frames, 'frame')}", param="file",
                             hint="a video has one frame size: resize before the writer, or "
                                  "write images with ImageWriter")
        if self._pad != (0, 0):
            image = cv2.copyMakeBorder(image, 0, self._pad[0], 0, self._pad[1],
                                       cv2.BORDER_CONSTANT, value=(0, 0, 0))
        # encoded on the block's thread; a copy, since the producer may reuse its array
        writer, frame_copy = self._writer, image.copy()
        self._background.submit(lambda: writer.write(frame_copy))
        self._frames += 1

    def _close(self):
        writer = getattr(self, "_writer", None)
        if writer is None:
            return None
        self._writer = None
        background, self._background = self._background, None
        try:
            background.close()
        finally:
            writer.release()
            os.replace(self._partial, self._final)
        self._parts += 1
        return self._final

    def stop(self):
        frames = getattr(self, "_frames", 0) if getattr(self, "_writer", None) else 0
        final = self._close()
        if final is not None:
            c.notice(self, f"wrote {counted(frames, 'frame')} ({self._fourcc}, "
                           f"{self._fps:g} fps) to {final}")
