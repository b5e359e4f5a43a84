"""The one declaration of a pinhole camera given by ViSP's intrinsics (vpCameraParameters
px, py, u0, v0 at an image size), shared by Normalize, PoseFromPoints and
PointTargetCamera, and the one function that builds its CameraModel.

The defaults are the visual-servoing review's camera, vpCameraParameters(840, 840, W / 2,
H / 2) at 640 x 480: px = py = 840 px, principal point (320, 240). So the camera that
renders the dots, the block that normalizes them and the block that finds the target's
pose agree when none is given. (u0, v0) = (W / 2, H / 2) is ViSP's example's principal
point, half a pixel right of and below the centre of the pixel grid ((W - 1) / 2, (H - 1)
/ 2), which CameraModel.from_fov cameras use.

A block takes these as class attributes (``px = PINHOLE["px"]``, as CameraGeometryBlock
takes _select.PARAMS), and its camera from `pinhole(self)`.
"""
from __future__ import annotations

import copy

import numpy as np
from servolink.runtime.api.camera_model import CameraModel
from servolink.runtime.api.errors import GraphError
from servolink.runtime.api.params import Param

PINHOLE = dict(
    resolution=Param("vector", [640, 480], length=2, integer=True, min=8, max=16384,
                     units="px", doc="pinhole camera: image size [W, H]"),
    px=Param("float", 840.0, min=0.0, strict_min=True, max=1e6, units="px",
             doc="pinhole camera: focal length along u, pixels per unit of x = X / Z "
                 "(ViSP's px)"),
    py=Param("float", None, min=0.0, strict_min=True, max=1e6, units="px",
             doc="pinhole camera: focal length along v (ViSP's py); default px"),
    u0=Param("float", None, min=-1e5, max=1e5, units="px",
             doc="pinhole camera: principal point column (ViSP's u0); default W / 2"),
    v0=Param("float", None, min=-1e5, max=1e5, units="px",
             doc="pinhole camera: principal point row (ViSP's v0); default H / 2"),
)
for _name, _decl in PINHOLE.items():
    _decl.name = _name


def optional(decl: Param, doc: str) -> Param:
    """`decl` (bounds, units, kind) with no value by default: a route a block takes only
    when the parameter is given (Normalize's hfov_deg)."""
    new = copy.copy(decl)
    new.default, new.required, new.doc = None, False, doc
    return new


def differs(value, default) -> bool:
    if default is None or value is None:
        return value is not default
    return not np.array_equal(np.asarray(value), np.asarray(default))


def given(block, names=tuple(PINHOLE)) -> list[str]:
    """The intrinsics among `names` the block holds at other than their defaults (the
    ones a camera file or another route would silently override)."""
    return [name for name in names
            if differs(getattr(block, name), block.params[name].default)]


def pinhole(block, kud: float = 0.0, kdu: float = 0.0) -> CameraModel:
    """The block's pinhole camera from resolution, px, py (default px), u0, v0 (default
    W / 2, H / 2), through CameraModel.from_visp (kud, kdu: ViSP's radial distortion)."""
    w, h = (int(v) for v in block.resolution)
    py = block.px if block.py is None else block.py
    u0 = w / 2.0 if block.u0 is None else block.u0
    v0 = h / 2.0 if block.v0 is None else block.v0
    try:
        return CameraModel.from_visp(w, h, block.px, py, u0, v0, kud=kud, kdu=kdu,
                                     name=block.path)
    except GraphError as exc:
        raise block.error(exc.message, param="px", hint=exc.hint) from None
