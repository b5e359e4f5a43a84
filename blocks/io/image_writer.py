import os
import tempfile

import cv2
from servolink.runtime.api.block import Block, In
from servolink.runtime.api.params import Param

from . import _files_and_pixels as c
from .background import BackgroundWriter


class ImageWriter(Block):
    """Write the input image to numbered files, every n-th sample hit.

    Files are `folder/pattern.format(n)` with n = first, first + 1, ... counting the
    images written (not the ticks), so with `every: 2` the hits 0, 2, 4 become
    frame_0000.png, frame_0001.png, frame_0002.png, and an ImageSequence reads them
    back. With `last_only: true` every write replaces one file, `folder/pattern` (a fixed
    name such as latest.png), for watching a run live. The format follows the extension
    (.png, .jpg, .bmp, .tif, .ppm, .pgm, .webp); uint8 images as they are (BGR H x W x 3,
    BGRA, gray H x W), uint16 for .png/.tif, bool masks as 0/255 and float images in
    [0, 1] (weights) scaled to 0..255. The folder is created on the first write. Each file
    is encoded in memory and renamed into place, so a reader never sees a half-written
    image and an existing file is replaced only by a complete one; an encoder failure is
    an error, never a silently missing frame. Encoding and writing run on the block's own
    thread (a PNG of a noisy 640x480 frame takes 8-27 ms), so a file appears a few
    milliseconds after its tick; stop() waits for all of them. When the disk falls 8 images
    behind, the graph waits for it (with last_only, a newer image replaces one still
    waiting, since it would overwrite it anyway).

        snap: {type: ImageWriter, params: {folder: out/frames, every: 10}}
    """

    inputs = (In("image", "image", doc="BGR uint8 H x W x 3, gray, mask or weights"),)
    states = ("_hits", "_numbered")
    folder = Param("str", doc="folder to write to (created if missing)")
    pattern = Param("str", "frame_{:04d}.png",
                    doc="file name, {} is the image number (a fixed name with last_only)")
    every = Param("int", 1, min=1, doc="write every n-th hit (the first hit is written)")
    first = Param("int", 0, min=0, doc="number of the first file")
    last_only = Param("bool", False, doc="overwrite one file, folder/pattern, each write")

    def check(self):
        c.check_pattern(self, "pattern", self.pattern, need_field=not self.last_only)
        ext = os.path.splitext(self.pattern)[1].lower()
        if ext not in c.IMAGE_EXTENSIONS or not cv2.haveImageWriter("x" + ext):
            raise self.error(f"{self.pattern!r} has no image extension OpenCV writes",
                             param="pattern", hint="accepted: a file name ending in "
                                                   + ", ".join(c.IMAGE_EXTENSIONS))

    def configure(self):
        self._folder = c.resolve(self.folder)
        probe = self._folder
        while not os.path.exists(probe):
            probe = os.path.dirname(probe)
        if not os.path.isdir(probe):
            where = "is a file" if probe == self._folder else f"is under the file {probe}"
            raise self.error(f"'{self.folder}' {where}, not a folder", param="folder",
                             hint="give a folder (it is created if missing)")
        self._ext = os.path.splitext(self.pattern)[1].lower()
        self._mode = c.file_mode()

    def start(self):
        self._close_writer()
        self._hits = 0
        self._numbered = 0  # images handed to the writer: the next file's number
        self._written = 0  # files in place
        self._reported = 0
        self._background = BackgroundWriter(self.path)

    def _name(self):
        if self.last_only:
            return os.path.join(self._folder, self.pattern)
        return os.path.join(self._folder, self.pattern.format(self.first + self._numbered))

    def output(self, image):
        if self._hits % self.every:
            return
        pixels = c.to_uint8(self, image, "image")
        if pixels.dtype != "uint8" and self._ext not in (".png", ".tif", ".tiff"):
            raise self.error(f"{pixels.dtype} pixels cannot be stored in a {self._ext} file",
                             param="pattern", hint="use .png or .tif for 16-bit images")
        name = self._name()
        self._numbered += 1
        # a copy: the writer reads it after this tick, when the producer may reuse its array
        pixels = pixels.copy()
        self._background.submit(lambda: self._write(name, pixels), replace=self.last_only)

    def _write(self, name, pixels):
        """On the writer thread: encode in memory, then write and rename into place."""
        folder = os.path.dirname(name)
        try:
            ok, data = cv2.imencode(self._ext, pixels)
        except cv2.error as exc:
            ok, data = False, str(exc).strip().splitlines()[-1]
        if not ok:
            raise self.error(f"cannot encode a {c.shape_text(pixels.shape)} {pixels.dtype} "
                             f"image as {self._ext}" + (f": {data}" if isinstance(data, str)
                                                         else ""), param="pattern",
                             hint="accepted: BGR, BGRA or gray images; .png for anything")
        try:
            os.makedirs(folder, exist_ok=True)
            handle, scratch = tempfile.mkstemp(dir=folder, prefix="." + os.path.basename(name),
                                               suffix=".partial")
            try:
                with os.fdopen(handle, "wb") as stream:
                    stream.write(data.tobytes())
                os.chmod(scratch, self._mode)
                os.replace(scratch, name)
                self._written += 1
            except BaseException:
                if os.path.exists(scratch):
                    os.unlink(scratch)
                raise
        except OSError as exc:
            raise self.error(f"cannot write {name}: {exc.strerror or exc}", param="folder",
                             hint="give a writable folder with free space") from None

    def _close_writer(self):
        background, self._background = getattr(self, "_background", None), None
        if background is not None:
            background.close()

    def update(self, image):
        self._hits += 1

    def stop(self):
        try:
            self._close_writer()
        finally:
            self._report_written()

    def _report_written(self):
        reported = getattr(self, "_reported", 0)
        written = getattr(self, "_written", 0)
        if written > reported and not self.last_only:
            files = c.span(self.pattern, self.first + reported, written - reported)
            c.notice(self, f"wrote {files} in {self._folder}")
        self._reported = written
