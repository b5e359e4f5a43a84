"""Camera calibration: `servolink calibrate` and the functions it is made of.

One camera (`calibrate_camera`) or a stereo pair (`calibrate_stereo`) from images of a
calibration target, as files in folders or as arrays, with OpenCV doing the work:

- targets (`parse_target`): a chessboard of C x R *inner corners* (OpenCV's pattern size:
  `chessboard:9x6:0.025` is the 10 x 7 squares board of OpenCV's samples, squares
  25 mm), a circles grid of C x R circles (`circles:4x11:0.02:asymmetric`, the spacing as
  OpenCV's calibration sample reads it: rows 0.02 m apart, circles in a row 0.04 m apart,
  every other row shifted by 0.02 m; `circles:7x6:0.03` a symmetric grid with circles
  0.03 m apart), and a ChArUco board of C x R *squares* (`charuco:5x7:0.04:0.03:
  DICT_5X5_100`: squares 40 mm, markers 30 mm, OpenCV's dictionary);
- detection: cv2.findChessboardCorners then cv2.cornerSubPix (the half window is 0.4 of
  the smallest distance between neighbouring corners, clamped to 2..11 px, so it never
  reaches the next corner); cv2.findCirclesGrid (blob centres); cv2.aruco.CharucoDetector
  (its corners are refined on the chessboard saddle points; a partly visible board gives
  the corners it sees);
- calibration: cv2.calibrateCamera per camera with every view where that camera sees the
  board (a pair where only one side found it still helps that side's intrinsics), then
  cv2.stereoCalibrate on the views both cameras saw, with CALIB_FIX_INTRINSIC (the
  intrinsics are the single-camera results; R and T are estimated), or, with
  `refine="joint"`, CALIB_USE_INTRINSIC_GUESS (both cameras' intrinsics refined with the
  pair's geometry);
- the report: RMS and per-view reprojection errors (the RMS over a view's points of the
  distance between the detected and the reprojected point), the corners' positions for a
  coverage picture, and warnings: fewer than 10 usable views, no corner within 10 % of an
  image edge or within 15 % of an image corner, a view whose error is above 3 x the
  median, files skipped (unreadable, of
  another size, board not found, a left without a right or the reverse, the board found
  in only one image of a pair), each by file name.

The results are servolink.runtime.api.camera_model's CameraModel and StereoModel, written
with their write() in OpenCV FileStorage YAML/XML or ROS camera_info YAML.
"""
from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from typing import Any, Iterable, Sequence

import cv2
import numpy as np

from ..api.errors import GraphError
from .calibrate_choices import DISTORTION_MODELS, TARGET_HINT

IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm", ".webp")
MIN_VIEWS = 10  # fewer usable views than this is a warning
CIRCLES_INCONSISTENT = ("circles grid found with a circle out of place (not midway between "
                        "its neighbours): view not used")
EDGE_FRACTION = 0.10  # a corner this close to an edge (fraction of the size) covers it
CORNER_FRACTION = 0.15  # ... and this close to both edges of an image corner covers that
OUTLIER_FACTOR = 3.0  # a view's error above this times the median is a warning

_SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-4)
_CALIB_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 200, 1e-12)


# -- targets --------------------------------------------------------------------------
@dataclass(frozen=True)
class Target:
    """A calibration target: its kind, size and spacing (metres)."""

    kind: str  # chessboard | circles | charuco
    cols: int
    rows: int
    square: float
    marker: float = 0.0  # charuco only
    dictionary: str = ""  # charuco only
    asymmetric: bool = False  # circles only

    def __str__(self) -> str:
        if self.kind == "charuco":
            return f"charuco:{self.cols}x{self.rows}:{self.square:g}:{self.marker:g}:" \
                   f"{self.dictionary}"
        extra = ":asymmetric" if self.asymmetric else ""
        return f"{self.kind}:{self.cols}x{self.rows}:{self.square:g}{extra}"

    @property
    def pattern_size(self) -> tuple[int, int]:
        return (self.cols, self.rows)

    def object_points(self) -> np.ndarray:
        """(N, 3) float32, the target's points in its own frame (z = 0), in the order the
        detector returns them (ChArUco: indexed by corner id)."""
        if self.kind == "charuco":
            return np.asarray(self.board().getChessboardCorners(), np.float32).reshape(-1, 3)
        pts = []
        for i in range(self.rows):
            for j in range(self.cols):
                if self.kind == "circles" and self.asymmetric:
                    pts.append(((2 * j + i % 2) * self.square, i * self.square, 0.0))
                else:
                    pts.append((j * self.square, i * self.square, 0.0))
        return np.array(pts, np.float32)

    def board(self) -> Any:
        """The cv2.aruco.CharucoBoard (charuco only)."""
        dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        return cv2.aruco.CharucoBoard((self.cols, self.rows), self.square, self.marker,
                                      dictionary)

    def min_points(self) -> int:
        """The fewest points a view needs to count (ChArUco views may be partial)."""
        return 6 if self.kind == "charuco" else self.cols * self.rows

    def detect(self, gray: np.ndarray) -> tuple[np.ndarray, np.ndarray] | str | None:
        """(image points (N, 2) float32, object points (N, 3) float32), None when the
        board is not found, or a str saying why a found board is not usable."""
        if self.kind == "chessboard":
            flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
            found, corners = cv2.findChessboardCorners(gray, self.pattern_size, flags=flags)
            if not found:
                return None
            corners = corners.reshape(-1, 2).astype(np.float32)
            half = subpix_half_window(corners, self.cols, self.rows)
            corners = cv2.cornerSubPix(gray, corners.reshape(-1, 1, 2), (half, half),
                                       (-1, -1), _SUBPIX_CRITERIA).reshape(-1, 2)
            return corners, self.object_points()
        if self.kind == "circles":
            flags = cv2.CALIB_CB_ASYMMETRIC_GRID if self.asymmetric else \
                cv2.CALIB_CB_SYMMETRIC_GRID
            params = cv2.SimpleBlobDetector_Params()
            params.minArea = 9.0
            params.maxArea = float(gray.shape[0] * gray.shape[1]) / 8.0
            detector = cv2.SimpleBlobDetector_create(params)
            found, centres = cv2.findCirclesGrid(gray, self.pattern_size, flags=flags,
                                                 blobDetector=detector)
            if not found:
                return None
            centres = centres.reshape(-1, 2).astype(np.float32)
            if not grid_is_consistent(centres, self.cols, self.rows, self.asymmetric):
                return CIRCLES_INCONSISTENT  # a circle put at another's place
            return centres, self.object_points()
        markers = cv2.aruco.DetectorParameters()
        markers.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        detector = cv2.aruco.CharucoDetector(self.board(), cv2.aruco.CharucoParameters(),
                                             markers)
        corners, ids, _marker_corners, _marker_ids = detector.detectBoard(gray)
        if ids is None or len(ids) < self.min_points():
            return None
        ids = ids.reshape(-1)
        corners = corners.reshape(-1, 2).astype(np.float32)
        return corners, self.object_points()[ids]


def grid_is_consistent(points: np.ndarray, cols: int, rows: int, asymmetric: bool = False,
                       tolerance: float = 0.25) -> bool:
    """False when a found circles grid has a point out of place: along each row, and each
    column (an asymmetric grid's columns: every other row, whose circles line up), a point
    must lie near the midpoint of its two neighbours: |a + c - 2 b| within tolerance x
    |c - a| / 2 (a point at a row's end off by e gives e, one inside gives 2 e).
    Perspective and lens distortion bend a grid by a few per cent of a step; a circle
    assigned to its neighbour's place (cv2.findCirclesGrid does that on some tilted views)
    is off by a whole step."""
    grid = np.asarray(points, float).reshape(rows, cols, 2)
    step = 2 if asymmetric else 1
    triples = [(grid[:, :-2], grid[:, 1:-1], grid[:, 2:])]
    if rows > 2 * step:
        triples.append((grid[:-2 * step], grid[step:-step], grid[2 * step:]))
    for a, b, c in triples:
        off = np.linalg.norm(a + c - 2 * b, axis=-1)
        half = np.linalg.norm(c - a, axis=-1) / 2
        if (off > tolerance * half).any():
            return False
    return True


def subpix_half_window(corners: np.ndarray, cols: int, rows: int) -> int:
    """cornerSubPix's half window: 0.4 of the smallest distance between neighbouring
    corners of the grid (row-major, cols per row), clamped to 2..11 px."""
    grid = corners.reshape(rows, cols, 2)
    gaps = []
    if cols > 1:
        gaps.append(np.linalg.norm(np.diff(grid, axis=1), axis=2).min())
    if rows > 1:
        gaps.append(np.linalg.norm(np.diff(grid, axis=0), axis=2).min())
    smallest = min(gaps) if gaps else 20.0
    return int(min(11, max(2, math.floor(0.4 * smallest))))


def parse_target(text: str, option: str = "--target") -> Target:
    """chessboard:9x6:0.025, circles:4x11:0.02[:asymmetric|:symmetric],
    charuco:5x7:0.04:0.03:DICT_5X5_100 -> Target; a GraphError naming the option and
    what is accepted otherwise."""
    parts = [p.strip() for p in str(text).split(":")]
    kind = parts[0].lower()

    def bad(what: str) -> GraphError:
        return GraphError(f"{option} {text}: {what}", hint=f"accepted: {TARGET_HINT}")

    if kind not in ("chessboard", "circles", "charuco"):
        return _raise(bad(f"unknown target kind {parts[0]!r}"))
    need = {"chessboard": (3, 3), "circles": (3, 4), "charuco": (5, 5)}[kind]
    if not need[0] <= len(parts) <= need[1]:
        raise bad(f"a {kind} target has {need[0]}" +
                  (f" or {need[1]}" if need[1] != need[0] else "") + " fields separated by ':'")
    size = re.fullmatch(r"(\d+)[xX](\d+)", parts[1])
    if not size:
        raise bad(f"size {parts[1]!r} is not COLSxROWS (whole numbers, as 9x6)")
    cols, rows = int(size.group(1)), int(size.group(2))
    smallest = 3 if kind != "charuco" else 3
    if cols < smallest or rows < smallest:
        raise bad(f"size {cols}x{rows}: at least {smallest}x{smallest}")
    if kind == "chessboard" and cols == rows:
        # OpenCV cannot tell a square board's orientation: the views' corners would flip
        raise bad(f"a square chessboard ({cols}x{rows}) has no orientation; use one with "
                  "unequal sides (as 9x6)")
    square = _length(parts[2], bad, "the square size" if kind != "circles" else "the spacing")
    if kind == "chessboard":
        return Target(kind, cols, rows, square)
    if kind == "circles":
        asym = False
        if len(parts) == 4:
            if parts[3].lower() not in ("asymmetric", "symmetric"):
                raise bad(f"{parts[3]!r}: the fourth field is asymmetric or symmetric")
            asym = parts[3].lower() == "asymmetric"
        return Target(kind, cols, rows, square, asymmetric=asym)
    marker = _length(parts[3], bad, "the marker size")
    if marker >= square:
        raise bad(f"the marker ({marker:g} m) must be smaller than the square ({square:g} m)")
    name = parts[4].upper()
    if not hasattr(cv2, "aruco"):  # the opencv-python wheels have it from 4.7 on
        raise GraphError(f"{option} {text}: ChArUco targets need cv2.aruco, which OpenCV "
                         f"{cv2.__version__} here does not have",
                         hint="install opencv-python-headless 4.7 or later (pip), or use "
                              "a chessboard or a circles grid")
    names = sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_") and n.upper() == n)
    if name not in names:
        from ..api.errors import suggest
        raise GraphError(f"{option} {text}: unknown ArUco dictionary {parts[4]!r}",
                         hint=suggest(name, names, "a cv2.aruco dictionary"))
    target = Target(kind, cols, rows, square, marker, name)
    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))
    markers = (cols * rows) // 2
    if markers > dictionary.bytesList.shape[0]:
        raise bad(f"{cols}x{rows} squares need {markers} markers, {name} has "
                  f"{dictionary.bytesList.shape[0]}")
    return target


def _raise(exc: Exception) -> Any:
    raise exc


def _length(text: str, bad: Any, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise bad(f"{what} {text!r} is not a number (metres)") from None
    if not (value > 0 and math.isfinite(value)):
        raise bad(f"{what} {text!r} must be a length > 0 in metres")
    return value


# -- images ---------------------------------------------------------------------------
@dataclass
class View:
    """One image of the target: its name, the detected points, or why it was skipped."""

    name: str
    image_points: np.ndarray | None = None  # (N, 2) float32
    object_points: np.ndarray | None = None  # (N, 3) float32
    size: tuple[int, int] | None = None  # (W, H)
    skipped: str | None = None


def list_images(folder: str, option: str = "--left") -> list[str]:
    """The image files of a folder, sorted by name (numbers in names sort as numbers)."""
    if not os.path.isdir(folder):
        raise GraphError(f"{option} {folder}: not a folder",
                         hint="a folder holding the calibration images (.png, .jpg, ...)")
    names = [n for n in os.listdir(folder) if n.lower().endswith(IMAGE_EXTENSIONS)]
    if not names:
        raise GraphError(f"{option} {folder}: no image files in it",
                         hint="accepted: " + ", ".join(IMAGE_EXTENSIONS))
    return [os.path.join(folder, n) for n in sorted(names, key=_natural)]


def _natural(name: str) -> list[Any]:
    return [int(p) if p.isdigit() else p.lower() for p in re.split(r"(\d+)", name)]


def _load(item: Any) -> tuple[str, np.ndarray | None]:
    """(name, gray image or None when unreadable) from a path or a (name, array)."""
    if isinstance(item, (str, os.PathLike)):
        path = os.fspath(item)
        image = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
        return os.path.basename(path), image
    name, image = item
    image = np.asarray(image)
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    return str(name), image


def detect_views(images: Iterable[Any], target: Target) -> list[View]:
    """Detect the target in every image. Images of another size than the first readable
    one are skipped (a camera calibrates at one resolution)."""
    views = []
    size = None
    for item in images:
        name, gray = _load(item)
        if gray is None:
            views.append(View(name, skipped="not an image OpenCV can read"))
            continue
        this = (int(gray.shape[1]), int(gray.shape[0]))
        if size is None:
            size = this
        if this != size:
            views.append(View(name, size=this, skipped=f"{this[0]}x{this[1]}, not the "
                              f"{size[0]}x{size[1]} of the first image"))
            continue
        found = target.detect(gray)
        if found is None or isinstance(found, str):
            views.append(View(name, size=this, skipped=found or f"{target.kind} not found"))
            continue
        views.append(View(name, found[0], found[1], this))
    return views


def _images(source: Any, option: str) -> list[Any]:
    if isinstance(source, (str, os.PathLike)):
        return list_images(os.fspath(source), option)
    return list(source)


# -- the report -----------------------------------------------------------------------
@dataclass
class CameraReport:
    """What one camera's calibration found."""

    name: str
    image_size: tuple[int, int]
    rms: float
    per_view: list[tuple[str, float]]  # (view name, RMS reprojection error px)
    points: np.ndarray  # (M, 2) every detected point of the used views, for coverage
    skipped: list[tuple[str, str]] = field(default_factory=list)  # (file name, why)
    warnings: list[str] = field(default_factory=list)
    flags: int = 0
    view_sizes: list[int] = field(default_factory=list)  # points per used view, in order

    @property
    def used(self) -> list[str]:
        return [n for n, _e in self.per_view]


@dataclass
class StereoReport:
    """A stereo calibration: each camera's report and the pair's."""

    left: CameraReport
    right: CameraReport
    rms: float  # cv2.stereoCalibrate's RMS over both images of every pair
    per_view: list[tuple[str, float, float]]  # (pair name, left error, right error) px
    skipped: list[tuple[str, str]] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    refine: str = "fixed"
    flags: int = 0

    @property
    def used(self) -> list[str]:
        return [n for n, _l, _r in self.per_view]


def _view_errors(views: list[View], K: np.ndarray, dist: np.ndarray, rvecs: Sequence[Any],
                 tvecs: Sequence[Any]) -> list[tuple[str, float]]:
    out = []
    for view, r, t in zip(views, rvecs, tvecs):
        proj, _ = cv2.projectPoints(view.object_points, r, t, K, dist)
        d = proj.reshape(-1, 2) - view.image_points
        out.append((view.name, float(np.sqrt(np.mean(np.sum(d * d, axis=1))))))
    return out


def _coverage_warnings(points: np.ndarray, size: tuple[int, int], who: str) -> list[str]:
    W, H = size
    mu, mv = EDGE_FRACTION * W, EDGE_FRACTION * H
    edges = {"left": points[:, 0] < mu, "right": points[:, 0] > W - 1 - mu,
             "top": points[:, 1] < mv, "bottom": points[:, 1] > H - 1 - mv}
    missing = [name for name, near in edges.items() if not near.any()]
    out = []
    if missing:
        out.append(f"{who}no corner within {EDGE_FRACTION:.0%} of the {', '.join(missing)} "
                   f"edge{'s' if len(missing) > 1 else ''} of the image: the distortion "
                   "there is extrapolated; take views with the board near those edges")
    # the image corners are where the distortion is largest and least constrained
    cu, cv = CORNER_FRACTION * (W - 1), CORNER_FRACTION * (H - 1)
    near_u = {"left": points[:, 0] <= cu, "right": points[:, 0] >= W - 1 - cu}
    near_v = {"top": points[:, 1] <= cv, "bottom": points[:, 1] >= H - 1 - cv}
    bare = [f"{v}-{u}" for v in near_v for u in near_u if not (near_u[u] & near_v[v]).any()]
    if bare:
        out.append(f"{who}no corner within {CORNER_FRACTION:.0%} of the image's "
                   f"{', '.join(bare)} corner{'s' if len(bare) > 1 else ''}: the distortion "
                   "is largest there and would be extrapolated; take views with the board "
                   "pushed into those corners")
    return out


def _outlier_warnings(errors: list[tuple[str, float]], who: str) -> list[str]:
    if len(errors) < 3:
        return []
    median = float(np.median([e for _n, e in errors]))
    return [f"{who}view {name}: reprojection error {e:.3f} px is above {OUTLIER_FACTOR:g} x "
            f"the median {median:.3f} px (a blurred or moved view, or a bent board: "
            "consider removing it)"
            for name, e in errors if e > OUTLIER_FACTOR * median and e > 0.05]


def distortion_flags(model: str) -> int:
    """cv2.calibrateCamera flags for a distortion model: none (no distortion), radial2
    (k1, k2, p1, p2; k3 = 0), plumb_bob (k1, k2, p1, p2, k3: OpenCV's default) or rational
    (k1..k6, p1, p2)."""
    if model == "none":
        return (cv2.CALIB_FIX_K1 | cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3 |
                cv2.CALIB_ZERO_TANGENT_DIST)
    if model == "radial2":
        return cv2.CALIB_FIX_K3
    if model == "plumb_bob":
        return 0
    if model == "rational":
        return cv2.CALIB_RATIONAL_MODEL
    raise GraphError(f"--distortion {model}: unknown model",
                     hint="accepted: " + ", ".join(DISTORTION_MODELS))


def _calibrate_views(views: list[View], size: tuple[int, int], flags: int
                     ) -> tuple[float, np.ndarray, np.ndarray, list[Any], list[Any]]:
    obj = [v.object_points for v in views]
    img = [v.image_points for v in views]
    rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(obj, img, size, None, None, flags=flags,
                                                     criteria=_CALIB_CRITERIA)
    return float(rms), K, dist.reshape(-1), list(rvecs), list(tvecs)


def _camera_model(K: np.ndarray, dist: np.ndarray, size: tuple[int, int], name: str) -> Any:
    from ..api.camera_model import CameraModel

    d = [float(x) for x in np.asarray(dist).reshape(-1)]
    d = d[:8] if len(d) > 5 and any(d[5:8]) else d[:5]
    d += [0.0] * (5 - len(d))
    return CameraModel(width=int(size[0]), height=int(size[1]), fx=float(K[0, 0]),
                       fy=float(K[1, 1]), cx=float(K[0, 2]), cy=float(K[1, 2]),
                       skew=float(K[0, 1]), dist=tuple(d), name=name)


def _usable(views: list[View], target: Target, who: str) -> tuple[list[View], list[View]]:
    used = [v for v in views if v.skipped is None]
    if not used:
        raise GraphError(f"{who}: the {target.kind} {target} was found in none of the "
                         f"{len(views)} images",
                         hint=_not_found_hint(target, views))
    if len(used) < 3:
        raise GraphError(f"{who}: the {target.kind} was found in only {len(used)} image"
                         f"{'s' if len(used) > 1 else ''} ({', '.join(v.name for v in used)})",
                         hint="calibration needs at least 3 views (10 or more, the board "
                              "tilted and moved over the whole image)")
    return used, [v for v in views if v.skipped is not None]


def _not_found_hint(target: Target, views: list[View]) -> str:
    if target.kind == "chessboard":
        return (f"check the size: {target.cols}x{target.rows} counts the inner corners "
                f"(a board of {target.cols + 1} x {target.rows + 1} squares), and that the "
                "whole board is in the picture")
    if target.kind == "circles":
        return f"check the size ({target.cols}x{target.rows} circles) and whether the grid " \
               "is asymmetric (add :asymmetric)"
    return (f"check the size ({target.cols}x{target.rows} squares), the dictionary "
            f"{target.dictionary} and the marker size")


def calibrate_camera(images: Any, target: Target | str, distortion: str = "plumb_bob",
                     name: str = "", flags: int | None = None) -> tuple[Any, CameraReport]:
    """Calibrate one camera from a folder (str) or a list of paths or (name, image)
    pairs. Returns (CameraModel, CameraReport). flags (cv2.CALIB_*) replace the
    distortion model's when given."""
    target = parse_target(target) if isinstance(target, str) else target
    who = name or (os.fspath(images) if isinstance(images, (str, os.PathLike)) else "camera")
    views = detect_views(_images(images, "--left"), target)
    return _calibrate_detected(views, target, distortion, name, flags, who)


def _calibrate_detected(views: list[View], target: Target, distortion: str, name: str,
                        flags: int | None, who: str, prefix: str = ""
                        ) -> tuple[Any, CameraReport]:
    used, skipped = _usable(views, target, who)
    size = used[0].size
    flags = distortion_flags(distortion) if flags is None else int(flags)
    rms, K, dist, rvecs, tvecs = _calibrate_views(used, size, flags)
    errors = _view_errors(used, K, dist, rvecs, tvecs)
    points = np.concatenate([v.image_points for v in used])
    warnings = []
    if len(used) < MIN_VIEWS:
        warnings.append(f"{prefix}only {len(used)} usable views: take at least {MIN_VIEWS}, "
                        "the board tilted and moved over the whole image")
    warnings += _coverage_warnings(points, size, prefix)
    warnings += _outlier_warnings(errors, prefix)
    report = CameraReport(name or who, size, rms, errors, points,
                          [(v.name, v.skipped) for v in skipped], warnings, flags,
                          [len(v.image_points) for v in used])
    return _camera_model(K, dist, size, name), report


# -- stereo ---------------------------------------------------------------------------
_SIDE = re.compile(r"left|right", re.IGNORECASE)


def pair_key(name: str) -> str:
    """The name a left and a right file share: the file name without its extension and
    without the first 'left' or 'right' in it (left_0003.png and right_0003.jpg pair, as
    do cam/left/img3.png and cam/right/img3.png)."""
    stem = os.path.splitext(os.path.basename(name))[0]
    return _SIDE.sub("", stem, count=1).lower()


def _side_files(folder: str, side: str, same: bool, option: str) -> list[str]:
    files = list_images(folder, option)
    if same:  # one folder holding both: the files named for this side
        files = [f for f in files if side in os.path.basename(f).lower()]
        if not files:
            raise GraphError(f"{option} {folder}: no file with '{side}' in its name",
                             hint="with one folder for both cameras, name the files "
                                  "left_0000.png, right_0000.png, ...")
    return files


def pair_images(left: Any, right: Any) -> tuple[list[tuple[str, Any, Any]], list[tuple[str, str]]]:
    """Pair left and right images by pair_key (folders) or by position (lists). Returns
    ([(pair name, left item, right item)], [(file name, why skipped)])."""
    if isinstance(left, (str, os.PathLike)) and isinstance(right, (str, os.PathLike)):
        same = os.path.realpath(left) == os.path.realpath(right)
        lfiles = _side_files(os.fspath(left), "left", same, "--left")
        rfiles = _side_files(os.fspath(right), "right", same, "--right")
        lkeys = {pair_key(f): f for f in lfiles}
        rkeys = {pair_key(f): f for f in rfiles}
        pairs, skipped = [], []
        for key, f in lkeys.items():
            if key in rkeys:
                pairs.append((os.path.basename(f), f, rkeys[key]))
            else:
                skipped.append((os.path.basename(f), "no right image with the same name"))
        for key, f in rkeys.items():
            if key not in lkeys:
                skipped.append((os.path.basename(f), "no left image with the same name"))
        if not pairs:
            raise GraphError(f"--left {left} and --right {right}: no file names in common",
                             hint="a pair's files share their name, but for 'left'/'right' "
                                  "(left/img01.png and right/img01.png, or left_0001.png and "
                                  "right_0001.png)")
        return pairs, skipped
    lefts, rights = list(_images(left, "--left")), list(_images(right, "--right"))
    pairs = []
    for a, b in zip(lefts, rights):
        pname = a[0] if isinstance(a, tuple) else os.path.basename(os.fspath(a))
        pairs.append((pname, a, b))
    skipped = []
    if len(lefts) != len(rights):
        extra = lefts[len(rights):] if len(lefts) > len(rights) else rights[len(lefts):]
        side = "right" if len(lefts) > len(rights) else "left"
        for item in extra:
            nm = item[0] if isinstance(item, tuple) else os.path.basename(os.fspath(item))
            skipped.append((nm, f"no {side} image: {len(lefts)} left and {len(rights)} "
                            "right images"))
    return pairs, skipped


def calibrate_stereo(left: Any, right: Any, target: Target | str,
                     distortion: str = "plumb_bob", refine: str = "fixed",
                     flags: int | None = None, names: tuple[str, str] = ("left", "right")
                     ) -> tuple[Any, StereoReport]:
    """Calibrate a stereo pair from two folders (files paired by name, see pair_key) or
    two lists of paths or (name, image) pairs (paired by position).

    Each camera is calibrated alone on every view where it found the board; then
    cv2.stereoCalibrate on the pairs where both found it (ChArUco: on the corners both
    saw), with CALIB_FIX_INTRINSIC (refine="fixed") or CALIB_USE_INTRINSIC_GUESS
    (refine="joint"). Returns (StereoModel, StereoReport)."""
    from ..api.camera_model import StereoModel

    if refine not in ("fixed", "joint"):
        raise GraphError(f"--refine {refine}: unknown", hint="accepted: fixed, joint")
    target = parse_target(target) if isinstance(target, str) else target
    pairs, skipped = pair_images(left, right)
    lviews = detect_views([p[1] for p in pairs], target)
    rviews = detect_views([p[2] for p in pairs], target)
    for view, (pname, _a, _b) in zip(lviews, pairs):
        view.name = pname
    for view, (pname, _a, _b) in zip(rviews, pairs):
        view.name = pname
    lsize = next((v.size for v in lviews if v.skipped is None), None)
    rsize = next((v.size for v in rviews if v.skipped is None), None)
    if lsize is not None and rsize is not None and lsize != rsize:
        raise GraphError(f"the left images are {lsize[0]}x{lsize[1]}, the right "
                         f"{rsize[0]}x{rsize[1]}",
                         hint="a stereo pair is calibrated at one resolution for both cameras")
    lmodel, lrep = _calibrate_detected(lviews, target, distortion, names[0], flags,
                                       f"left ({_where(left)})", "left: ")
    rmodel, rrep = _calibrate_detected(rviews, target, distortion, names[1], flags,
                                       f"right ({_where(right)})", "right: ")
    both_obj, both_l, both_r, both_names = [], [], [], []
    for pname, lv, rv in zip([p[0] for p in pairs], lviews, rviews):
        if lv.skipped and rv.skipped:
            skipped.append((pname, f"board not found in either image ({lv.skipped})"))
            continue
        if lv.skipped or rv.skipped:
            side, why = ("left", lv.skipped) if lv.skipped else ("right", rv.skipped)
            skipped.append((pname, f"{side} image: {why}; the pair is not used for the "
                                   "stereo geometry"))
            continue
        obj, li, ri = _common(lv, rv, target)
        if obj is None:
            skipped.append((pname, "fewer than 6 corners seen by both cameras"))
            continue
        both_obj.append(obj)
        both_l.append(li)
        both_r.append(ri)
        both_names.append(pname)
    if len(both_names) < 1:
        raise GraphError("no pair where both cameras found the board",
                         hint="the stereo geometry needs views of the board seen whole by "
                              "both cameras at once")
    size = lrep.image_size
    K1, D1 = lmodel.K(), lmodel.dist_coeffs()
    K2, D2 = rmodel.K(), rmodel.dist_coeffs()
    if flags is None:
        sflags = distortion_flags(distortion)
    else:
        sflags = int(flags)
    sflags |= cv2.CALIB_FIX_INTRINSIC if refine == "fixed" else cv2.CALIB_USE_INTRINSIC_GUESS
    if len(D1) == 8 or len(D2) == 8:
        sflags |= cv2.CALIB_RATIONAL_MODEL
    result = cv2.stereoCalibrate(both_obj, both_l, both_r, K1.copy(), D1.copy(), K2.copy(),
                                 D2.copy(), size, flags=sflags, criteria=_CALIB_CRITERIA)
    rms, K1, D1, K2, D2, R, T = result[:7]
    if refine == "joint":
        lmodel = _camera_model(K1, D1, size, names[0])
        rmodel = _camera_model(K2, D2, size, names[1])
    # per-pair errors: each image's points reprojected through the left pose (solvePnP on
    # the left image with the final left model) and the pair's R, T
    per_view = []
    for pname, obj, li, ri in zip(both_names, both_obj, both_l, both_r):
        ok, rvec, tvec = cv2.solvePnP(obj, li, K1, D1, flags=cv2.SOLVEPNP_ITERATIVE)
        Rl, _ = cv2.Rodrigues(rvec)
        Rr = R @ Rl
        tr = R @ tvec.reshape(3, 1) + T.reshape(3, 1)
        pl, _ = cv2.projectPoints(obj, rvec, tvec, K1, D1)
        pr, _ = cv2.projectPoints(obj, cv2.Rodrigues(Rr)[0], tr, K2, D2)
        el = float(np.sqrt(np.mean(np.sum((pl.reshape(-1, 2) - li) ** 2, axis=1))))
        er = float(np.sqrt(np.mean(np.sum((pr.reshape(-1, 2) - ri) ** 2, axis=1))))
        per_view.append((pname, el, er))
    warnings = list(lrep.warnings) + list(rrep.warnings)
    if len(both_names) < MIN_VIEWS:
        warnings.append(f"only {len(both_names)} pairs with the board in both images: take "
                        f"at least {MIN_VIEWS}")
    median = float(np.median([max(a, b) for _n, a, b in per_view]))
    if len(per_view) >= 3:
        for pname, a, b in per_view:
            if max(a, b) > OUTLIER_FACTOR * median and max(a, b) > 0.05:
                warnings.append(f"pair {pname}: stereo reprojection error {max(a, b):.3f} px "
                                f"is above {OUTLIER_FACTOR:g} x the median {median:.3f} px (the "
                                "two images not taken at the same moment, or the board moved)")
    for name, why in skipped:
        if "no left image" in why or "no right image" in why:
            warnings.append(f"{name}: {why}")
    stereo = StereoModel(left=lmodel, right=rmodel, R=np.asarray(R, float),
                         T=np.asarray(T, float).reshape(3))
    report = StereoReport(lrep, rrep, float(rms), per_view, skipped, warnings, refine, sflags)
    return stereo, report


def _where(source: Any) -> str:
    return os.fspath(source) if isinstance(source, (str, os.PathLike)) else "images"


def _common(lv: View, rv: View, target: Target
            ) -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray | None]:
    """The object points both views saw, with each view's image points (chessboards and
    grids: all of them; ChArUco: the corner ids in common)."""
    if target.kind != "charuco":
        li, ri = lv.image_points, rv.image_points
        if not target.asymmetric and float(np.dot(li[-1] - li[0], ri[-1] - ri[0])) < 0:
            # a chessboard / symmetric grid looks the same turned by 180 deg: OpenCV may
            # number one image's points from the other end; the pair must agree
            ri = ri[::-1].copy()
        return lv.object_points, li, ri
    lo = {tuple(p): i for i, p in enumerate(lv.object_points.tolist())}
    keep_l, keep_r = [], []
    for j, p in enumerate(rv.object_points.tolist()):
        i = lo.get(tuple(p))
        if i is not None:
            keep_l.append(i)
            keep_r.append(j)
    if len(keep_l) < target.min_points():
        return None, None, None
    return (lv.object_points[keep_l], lv.image_points[keep_l], rv.image_points[keep_r])


# -- pictures and text ----------------------------------------------------------------
def coverage_image(report: CameraReport, width: int = 640) -> np.ndarray:
    """A picture of where the corners fell: the image frame, the 10 % edge bands shaded,
    every detected point of the used views as a dot coloured by view, and each view's
    outline (convex hull). BGR uint8."""
    W, H = report.image_size
    scale = width / float(W)
    h = max(1, int(round(H * scale)))
    img = np.full((h, width, 3), 255, np.uint8)
    band = (235, 235, 235)
    mu, mv = int(round(EDGE_FRACTION * width)), int(round(EDGE_FRACTION * h))
    img[:mv, :] = band
    img[h - mv:, :] = band
    img[:, :mu] = band
    img[:, width - mu:] = band
    start = 0
    n_views = max(1, len(report.per_view))
    sizes = report.view_sizes or [len(report.points)]
    for k, count in enumerate(sizes):
        pts = report.points[start:start + count] * scale
        start += count
        hue = int(179 * k / n_views)
        colour = cv2.cvtColor(np.uint8([[[hue, 220, 200]]]), cv2.COLOR_HSV2BGR)[0, 0]
        colour = tuple(int(c) for c in colour)
        hull = cv2.convexHull(pts.astype(np.float32)).astype(np.int32)
        cv2.polylines(img, [hull], True, colour, 1, cv2.LINE_AA)
        for u, v in pts:
            cv2.circle(img, (int(round(u)), int(round(v))), 2, colour, -1, cv2.LINE_AA)
    cv2.rectangle(img, (0, 0), (width - 1, h - 1), (0, 0, 0), 1)
    label = f"{report.name}: {len(report.per_view)} views, RMS {report.rms:.3f} px"
    cv2.putText(img, label, (8, h - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1,
                cv2.LINE_AA)
    return img


def write_coverage(report: CameraReport, path: str) -> str:
    folder = os.path.dirname(path)
    if folder:
        os.makedirs(folder, exist_ok=True)
    if not cv2.imwrite(path, coverage_image(report)):
        raise GraphError(f"cannot write the coverage picture {path}",
                         hint="a .png path in a folder you can write")
    return path


def summary(report: CameraReport | StereoReport, model: Any) -> str:
    """The text printed for the user."""
    lines = []
    if isinstance(report, StereoReport):
        for side, rep, cam in (("left", report.left, model.left),
                               ("right", report.right, model.right)):
            lines += _camera_lines(side, rep, cam)
        T = np.asarray(model.T, float).reshape(3)
        angle = math.degrees(np.linalg.norm(cv2.Rodrigues(np.asarray(model.R, float))[0]))
        lines.append(f"stereo ({'intrinsics fixed' if report.refine == 'fixed' else 'joint refine'}"
                     f"): {len(report.per_view)} pairs, RMS {report.rms:.3f} px, baseline "
                     f"{np.linalg.norm(T) * 1000:.2f} mm, T = [{T[0]:.5f}, {T[1]:.5f}, "
                     f"{T[2]:.5f}] m, rotation {angle:.3f} deg")
        worst = sorted(report.per_view, key=lambda r: -max(r[1], r[2]))[:3]
        lines.append("  worst pairs: " + ", ".join(f"{n} {max(a, b):.3f} px"
                                                   for n, a, b in worst))
        skipped = report.skipped
    else:
        lines += _camera_lines("camera", report, model)
        skipped = report.skipped
    for name, why in skipped:
        lines.append(f"skipped {name}: {why}")
    for text in report.warnings:
        lines.append(f"warning: {text}")
    return "\n".join(lines)


def _camera_lines(who: str, rep: CameraReport, cam: Any) -> list[str]:
    d = ", ".join(f"{x:.5g}" for x in cam.dist)
    worst = sorted(rep.per_view, key=lambda r: -r[1])[:3]
    return [f"{who}: {rep.image_size[0]}x{rep.image_size[1]}, {len(rep.per_view)} views, "
            f"RMS {rep.rms:.3f} px; fx {cam.fx:.3f} fy {cam.fy:.3f} cx {cam.cx:.3f} "
            f"cy {cam.cy:.3f} px; dist [{d}]",
            "  worst views: " + ", ".join(f"{n} {e:.3f} px" for n, e in worst)]


# -- capture from a running graph -----------------------------------------------------
def capture_from_graph(graph: str, cameras: str, target: Target, folder: str,
                       every: float | None = None, views: int = 20, on_key: bool = False,
                       max_ticks: int | None = None, realtime: bool | None = None,
                       sets: list[str] | None = None, out: Any = None, keys: Any = None
                       ) -> tuple[str, str | None]:
    """Run `graph` and keep views of its cameras: every `every` seconds of graph time, or
    on each line read from `keys` (a key press: Enter; 'q' or the end of the input ends)
    with on_key: paced on the clock, Enter takes the frame of the tick it arrives at; not
    paced (simulation), the graph waits for each Enter and takes the next frame. A view is
    kept (written as left_NNNN.png / right_NNNN.png in `folder`) only when the target is
    found in every camera's image; the others are reported. Ends after `views` views, or
    max_ticks ticks, or when the graph's source runs out. `cameras`: one or two signals
    'block.port' (comma-separated), or one block name whose outputs are left and right
    (StereoCamera, SyntheticStereo, ImageSequence) or image (CameraSource). realtime: pace
    the ticks on the clock (default: when the graph has a camera device, a block with
    wait_frame). Returns (left folder, right folder or None): the same folder."""
    import queue
    import sys
    import threading
    import time as _time

    from ..build.changes import parse_assignments
    from ..build.compiler import compile_file
    from ..run.scheduler import Simulator

    out = out or sys.stderr
    model = compile_file(graph, parse_assignments(sets or []))
    signals = _camera_signals(model, cameras)
    if realtime is None:
        realtime = any(cb.block.overrides("wait_frame") for cb in model.blocks)
    sim = Simulator(model)
    slots = [model.slot_of[s] for s in signals]
    os.makedirs(folder, exist_ok=True)
    sides = ["left", "right"][:len(signals)] if len(signals) == 2 else ["left"]
    presses: queue.Queue = queue.Queue()  # "view" per Enter, then "quit" (q or the end)
    if on_key:
        source = keys if keys is not None else sys.stdin

        def read_keys() -> None:
            for line in source:
                if line.strip().lower() == "q":
                    break
                presses.put("view")
            presses.put("quit")

        threading.Thread(target=read_keys, daemon=True).start()
        print("press Enter to take a view, q then Enter to finish", file=out)
    kept = 0
    next_time = 0.0
    tick = 0
    start = _time.monotonic()
    sim.start()
    try:
        while kept < views and (max_ticks is None or tick < max_ticks):
            if on_key and not realtime and presses.get() == "quit":
                break  # not paced: each Enter takes the next frame
            if not sim.advance(1):
                break  # the source ran out
            t = sim.clock.time_of(tick)
            tick += 1
            if realtime:
                delay = start + sim.clock.time_of(tick) - _time.monotonic()
                if delay > 0:
                    _time.sleep(delay)
            if on_key:
                if realtime:  # paced: the frame current when Enter came
                    try:
                        if presses.get_nowait() == "quit":
                            break
                    except queue.Empty:
                        continue
            else:
                if t + 1e-9 < next_time:
                    continue
                next_time = t + float(every or 1.0)
            images = [sim.slots[s] for s in slots]
            if any(img is None for img in images):
                continue
            found = [isinstance(target.detect(_gray(img)), tuple) for img in images]
            if not all(found):
                missing = [side for side, ok in zip(sides, found) if not ok]
                print(f"t = {t:g} s: {target.kind} not found in the {' and '.join(missing)} "
                      f"image; view not kept", file=out)
                continue
            for side, img in zip(sides, images):
                path = os.path.join(folder, f"{side}_{kept:04d}.png")
                if not cv2.imwrite(path, img):
                    raise GraphError(f"cannot write {path}", hint="a folder you can write")
            print(f"t = {t:g} s: view {kept + 1} of {views} kept", file=out)
            kept += 1
    finally:
        sim.stop()
    if kept == 0:
        raise GraphError(f"{graph}: no view of the {target.kind} was captured from "
                         f"{', '.join(signals)}",
                         hint="show the board to the cameras (whole, in both images)")
    return folder, (folder if len(signals) == 2 else None)


def _gray(image: np.ndarray) -> np.ndarray:
    image = np.asarray(image)
    if image.dtype != np.uint8:
        image = cv2.convertScaleAbs(image)
    return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image


def _camera_signals(model: Any, cameras: str) -> list[str]:
    from ..api.errors import suggest

    names = [c.strip() for c in cameras.split(",") if c.strip()]
    images = [s for s in model.slot_of if "." in s]
    if len(names) == 1 and names[0] in model.by_path:
        block = names[0]
        outs = [s.split(".", 1)[1] for s in model.slot_of if s.startswith(block + ".")]
        if "left" in outs and "right" in outs:
            return [f"{block}.left", f"{block}.right"]
        if "image" in outs:
            return [f"{block}.image"]
        raise GraphError(f"--cameras {cameras}: block {block} has no left/right or image "
                         "output", hint="name its image signals: --cameras block.port[,"
                                        "block.port]")
    if not 1 <= len(names) <= 2:
        raise GraphError(f"--cameras {cameras}: one or two cameras",
                         hint="a block (rig) or signals: left.image,right.image")
    for name in names:
        if name not in model.slot_of:
            raise GraphError(f"--cameras {cameras}: no signal {name!r} in the graph",
                             hint=suggest(name, list(model.by_path) + images,
                                          "a camera block or 'block.port'"))
    return names


# -- the command ----------------------------------------------------------------------
def _every(text: str | None) -> float | None:
    if text is None:
        return None
    value = text.strip().lower()
    value = value[:-1] if value.endswith("s") else value
    try:
        seconds = float(value)
    except ValueError:
        raise GraphError(f"--every {text}: not a time", hint="seconds, as 2s or 0.5") from None
    if not (seconds > 0 and math.isfinite(seconds)):
        raise GraphError(f"--every {text}: must be > 0", hint="seconds, as 2s or 0.5")
    return seconds


def run_command(args: Any) -> int:
    """`servolink calibrate` (its options: add_calibrate_parser in runtime/app/cli.py)."""
    import sys

    target = parse_target(args.target)
    distortion_flags(args.distortion)  # refused before any work
    fmt = args.format or _format_of(args.output)
    left, right = args.left, args.right
    if args.graph:
        if left or right:
            raise GraphError("give --graph or --left/--right, not both",
                             hint="--graph captures views into --save DIR, then calibrates")
        if not args.cameras:
            raise GraphError("--graph needs --cameras", hint="a camera block (rig) or "
                             "signals: --cameras left_cam.image,right_cam.image")
        if args.every is None and not args.on_key:
            raise GraphError("--graph needs --every TIME or --on-key",
                             hint="--every 2s takes a view every 2 s; --on-key on Enter")
        save = args.save or os.path.join(os.path.dirname(args.output) or ".", "views")
        left, right = capture_from_graph(args.graph, args.cameras, target, save,
                                         every=_every(args.every), views=args.views,
                                         on_key=args.on_key, max_ticks=args.max_ticks,
                                         realtime={"auto": None, "realtime": True,
                                                   "simulation": False}[args.mode],
                                         sets=args.set)
    elif not left:
        raise GraphError("give --left DIR (and --right DIR for a stereo pair), or --graph",
                         hint="servolink calibrate --target chessboard:9x6:0.025 --left "
                              "views/left --right views/right -o out/stereo.yaml")
    stem = os.path.splitext(args.output)[0]
    folder = os.path.dirname(args.output)
    if folder:
        os.makedirs(folder, exist_ok=True)
    if right:
        model, report = calibrate_stereo(left, right, target, distortion=args.distortion,
                                         refine=args.refine)
        extra = {"calibration_rms_px": report.rms,
                 "left_rms_px": report.left.rms, "right_rms_px": report.right.rms,
                 "target": str(target), "pairs_used": len(report.per_view)}
        if fmt == "ros":
            paths = (f"{stem}_left.yaml", f"{stem}_right.yaml")
            model.write_ros(*paths, alpha=args.alpha)
            written = list(paths)
        else:
            model.write(args.output, format=fmt, alpha=args.alpha, extra=extra)
            written = [args.output]
        pictures = [write_coverage(report.left, f"{stem}_coverage_left.png"),
                    write_coverage(report.right, f"{stem}_coverage_right.png")]
    else:
        model, report = calibrate_camera(left, target, distortion=args.distortion,
                                         name=args.name or "")
        model.write(args.output, format=fmt,
                    extra=None if fmt == "ros" else
                    {"calibration_rms_px": report.rms, "target": str(target),
                     "views_used": len(report.per_view)})
        written = [args.output]
        pictures = [write_coverage(report, f"{stem}_coverage.png")]
    print(summary(report, model))
    for path in written:
        print(f"wrote {path}", file=sys.stderr)
    print(f"coverage: {', '.join(pictures)}", file=sys.stderr)
    return 0


def _format_of(path: str) -> str:
    return "opencv-xml" if path.lower().endswith(".xml") else "opencv-yaml"
