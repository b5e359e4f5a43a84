import functools
import math

import cv2
import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param

OBJECT_COLUMNS = ("X", "Y", "Z_top", "height", "length", "width", "yaw_deg", "held")
_ROW_HINT = (f"an n x 8 float array, one row [{', '.join(OBJECT_COLUMNS)}] per object (mm, "
             "deg; height, length, width > 0), n = 0 allowed")
_NOISE_PAD = 32  # noise is a random window of a precomputed bank this much larger
_LIGHT = Param("record", fields={
    "position_mm": Param("vector", length=3, units="mm"),
    "power_w": Param("float", 100.0, min=0.0, max=1e5, units="W")})
# a box's corner k has the bits (long, short, up) of k; each face is a cycle of corners,
# with its outward normal in the box's axes (long, short, up)
_CORNER_BITS = np.array([[k & 1, k >> 1 & 1, k >> 2 & 1] for k in range(8)], dtype=float)
_FACE_CORNERS = np.array([(1, 3, 7, 5), (0, 4, 6, 2), (2, 6, 7, 3), (0, 1, 5, 4),
                          (4, 5, 7, 6), (0, 2, 3, 1)])
_FACE_NORMALS = np.array([(1.0, 0.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 1.0, 0.0),
                          (0.0, -1.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.0, -1.0)])


class TableStereo(Block):
    """Two downward cameras side by side over a table with boxes on it: the simulated
    cell's stereo pair (seed paper 004), with the table's lighting, perspective side faces
    and exact anti-aliased edges.

    Robot frame X, Y horizontal, Z up, mm; the table top at Z = table_z_mm. Both cameras
    are pinholes looking straight down, their optical centres camera_height_mm above the
    table, at center_mm -+ baseline_mm / 2 along X: the left camera at X + b/2, the right at
    X - b/2. Image +u runs along robot -X and the rows (v, down) along robot +Y (a half
    turn about the vertical: X falls as the column grows, as in the paper's Eq. 1), so
    the right camera sits at +b along the image's +u and x_left - x_right = f b / depth > 0.
    f = (W / 2) / tan(hfov_deg / 2) (377.4 px at 352 px and 50 deg), principal point
    ((W - 1) / 2, (H - 1) / 2). A point (X, Y, Z) lands at

        u = cx - f (X - X_c) / (Z_c - Z),   v = cy + f (Y - Y_c) / (Z_c - Z)

    (X_c, Y_c, Z_c the camera's centre; project() and back_project() compute both ways).
    A robot direction phi (ccw from +X) is the image angle phi + 180 = phi (mod 180),
    ccw on screen from +u. The defaults reproduce the paper's Table 1: a top face 30 mm
    above the table has f b / (982 - 30) = 93.0 px of disparity, one 114 mm above 102.0.
    The default centre [400, 0] puts the common view (about 680 x 750 mm on the table)
    over the region a SCARA with 400 + 250 mm links based at the origin reaches.

    Input `objects`: the world's n x 8 array, rows [X, Y, Z_top, height, length, width,
    yaw_deg, held]: a box with the centre of its top face at (X, Y, Z_top), its long
    side (length) along yaw_deg (ccw from +X); held rows are drawn where they are, like
    any other. Each camera draws a box's faces that face it (a convex box: their images
    tile its silhouette): off the camera's axis a box shows the side that faces the
    camera's nadir, between its top face and the principal point, and none beyond its
    top face's far edge (a box over the nadir shows its top face alone). Boxes are drawn
    in a painter's order from separating planes (of two disjoint boxes, the one on the
    camera's side of a plane between them is drawn later; distance decides for boxes
    that intersect). A face's colour is object_color times its shade, the table's
    table_color times its shade at each pixel, with

        shade = ambient + (1 - ambient) E / E_ref,   E = sum_i P_i max(0, n.(L_i - p)) / |L_i - p|^3

    (Lambert: point lights L_i of power P_i, the face's normal n, evaluated at the face's
    centre; the table's per pixel, so it shows the lights' gradient), E_ref the table's E
    below the rig's centre: the exposure is set there, where the table is table_color.
    Top faces face the lights and come out brighter than the sides. No shadows, no robot.

    Edges: each face's coverage of each pixel is the exact area of the pixel's square
    that the face's image covers (no supersampling: polygon_coverage(), Green's theorem
    over the polygon's edges within the square), so a flat face's coverage-weighted
    centroid is its image's centroid up to where the covered part of each edge pixel
    lies in it (under 0.01 px for a face of 20 px). A box is composited over what is
    behind it with its faces' summed coverage, so there is no seam between its faces.

    Then per frame and camera: additive white Gaussian noise of noise_std DN (a random
    window of a seeded precomputed noise bank, depending only on seed and the frame
    index) and rounding to uint8. When `objects` holds the same values as at the last
    frame the clean images are reused (`renders` counts the frames actually drawn);
    otherwise only the boxes whose rows changed are drawn again (a held box moving over
    still ones), the others' layers are composited as they were.

    Outputs `left`, `right`: uint8 H x W x 3 BGR images (fresh arrays each frame). Sample
    time: inherited. Feedthrough: objects.

        cameras: {type: TableStereo, params: {resolution: [352, 288], noise_std: 2}}
    """

    inputs = (In("objects", "array",
                 doc="n x 8 float64 [X, Y, Z_top, height, length, width, yaw_deg, held] "
                     "per box, mm and deg (n may be 0)"),)
    outputs = (
        Out("left", "image", initial=None, doc="left image, uint8 H x W x 3 BGR"),
        Out("right", "image", initial=None,
            doc="right image (the camera at robot -X of the left), uint8 H x W x 3 BGR"),
    )
    resolution = Param("vector", [352, 288], length=2, integer=True, min=8, max=16384,
                       units="px", doc="image size [W, H] (the paper's 288 rows x 352 "
                                       "columns)")
    hfov_deg = Param("float", 50.0, min=1.0, max=170.0, units="deg",
                     doc="horizontal field of view of each camera")
    baseline_mm = Param("float", 234.6, min=0.0, max=5000.0, units="mm",
                        doc="distance between the optical centres, along robot X")
    camera_height_mm = Param("float", 982.0, min=0.0, strict_min=True, max=20000.0,
                             units="mm", doc="height of the optical centres above the table")
    center_mm = Param("vector", [400.0, 0.0], length=2, units="mm",
                      doc="[X, Y] of the point midway between the optical centres")
    table_z_mm = Param("float", -249.0, min=-10000.0, max=10000.0, units="mm",
                       doc="Z of the table's surface, robot frame")
    table_color = Param("vector", [180, 180, 180], length=3, min=0, max=255, units="DN",
                        doc="[b, g, r] of the matte table below the rig's centre")
    object_color = Param("vector", [40, 40, 40], length=3, min=0, max=255, units="DN",
                         doc="[b, g, r] of a box's face lit as the table below the rig's "
                             "centre (dark: the paper's objects are the black pixels)")
    ambient = Param("float", 0.35, min=0.0, max=1.0,
                    doc="share of the light that comes from everywhere (1: no shading)")
    lights = Param("list", [{"position_mm": [50.0, 0.0, 733.0], "power_w": 100.0},
                            {"position_mm": [750.0, 0.0, 733.0], "power_w": 100.0}],
                   items=_LIGHT,
                   doc="point lights {position_mm: [X, Y, Z], power_w}; default two 100 W "
                       "lamps at the cameras' height, 233 mm beyond each camera along X")
    noise_std = Param("float", 2.0, min=0.0, max=255.0, units="DN", tunable=True,
                      doc="standard deviation of the additive sensor noise")
    seed = Param("int", 0, min=0, doc="seed of the noise")

    # -- parameters -------------------------------------------------------------------
    def check(self):
        for i, light in enumerate(self.lights):
            if light["position_mm"][2] <= self.table_z_mm:
                raise self.error(f"light {i} is at Z = {light['position_mm'][2]:g} mm, not "
                                 f"above the table (Z = {self.table_z_mm:g} mm)",
                                 param="lights",
                                 hint="give each light a position_mm [X, Y, Z] with Z above "
                                      "table_z_mm")
        if self.ambient < 1.0 and not self._reference_irradiance() > 0.0:
            raise self.error("no light reaches the table below the rig's centre, where the "
                             "exposure is set", param="lights",
                             hint="give at least one light with power_w > 0 above the "
                                  "table, or ambient: 1 (no shading)")

    def params_changed(self, names):
        if "noise_std" in names:
            self._noise_bank = None

    # -- geometry ---------------------------------------------------------------------
    @property
    def focal_px(self):
        """f = (W / 2) / tan(hfov / 2), pixels."""
        return (self.resolution[0] / 2.0) / math.tan(math.radians(self.hfov_deg) / 2.0)

    @property
    def size(self):
        """(W, H), pixels."""
        return int(self.resolution[0]), int(self.resolution[1])

    @property
    def principal_point(self):
        """(cx, cy) = ((W - 1) / 2, (H - 1) / 2)."""
        return (self.resolution[0] - 1) / 2.0, (self.resolution[1] - 1) / 2.0

    def camera_centre(self, side="left"):
        """The optical centre [X, Y, Z] (mm, robot frame) of side "left" or "right"."""
        half = self.baseline_mm / 2.0
        offset = {"left": half, "right": -half}.get(side)
        if offset is None:
            raise self.error(f"there is no camera {side!r}",
                             hint="side is 'left' or 'right'")
        return np.array([self.center_mm[0] + offset, self.center_mm[1],
                         self.table_z_mm + self.camera_height_mm])

    def project(self, points_mm, side="left"):
        """Pixel positions (N, 2) [u, v] of robot-frame points (N, 3) [X, Y, Z] mm (or one
        point (3,) -> (2,)) in camera `side`: u = cx - f (X - X_c) / (Z_c - Z), v = cy +
        f (Y - Y_c) / (Z_c - Z). Points at or above the camera's centre have no image:
        NaN."""
        p = np.asarray(points_mm, dtype=float)
        c = self.camera_centre(side)
        f = self.focal_px
        cx, cy = self.principal_point
        depth = c[2] - p[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.where(depth > 0, f / depth, np.nan)
        return np.stack([cx - s * (p[..., 0] - c[0]), cy + s * (p[..., 1] - c[1])], axis=-1)

    def back_project(self, uv, z_mm, side="left"):
        """The robot-frame points (N, 3) at height z_mm (a number or one per pixel) that
        camera `side` sees at pixels uv (N, 2) [u, v] (or one pixel (2,) -> (3,)): the
        inverse of project() on the plane Z = z_mm, which must be below the camera."""
        q = np.asarray(uv, dtype=float)
        z = np.broadcast_to(np.asarray(z_mm, dtype=float), q.shape[:-1])
        c = self.camera_centre(side)
        if not (z < c[2]).all():
            raise self.error(f"back_project at Z = {np.max(z):g} mm: not below the "
                             f"{side} camera (Z = {c[2]:g} mm)",
                             hint="give a height below the cameras, e.g. the table's "
                                  f"{self.table_z_mm:g}")
        s = (c[2] - z) / self.focal_px
        cx, cy = self.principal_point
        return np.stack([c[0] - s * (q[..., 0] - cx), c[1] + s * (q[..., 1] - cy), z],
                        axis=-1)

    def footprint(self, z_mm, side="left"):
        """The corners (4, 3) of what camera `side` sees of the plane Z = z_mm: the image's
        outer pixel edges (-0.5, -0.5) .. (W - 0.5, H - 0.5) back-projected, in the order
        top left, top right, bottom right, bottom left of the image. The common work space
        at that height is the intersection of the two cameras' footprints."""
        W, H = self.size
        corners = np.array([[-0.5, -0.5], [W - 0.5, -0.5], [W - 0.5, H - 0.5],
                            [-0.5, H - 0.5]])
        return self.back_project(corners, z_mm, side)

    # -- running ----------------------------------------------------------------------
    def start(self):
        self._noise_bank = None
        self._e_ref = self._reference_irradiance()
        self._tables = {side: self._table(side) for side in ("left", "right")}
        self._last_key = None
        self._clean = None
        self._layers = {}
        self.renders = 0

    def output(self, objects):
        boxes = self._boxes(objects)
        key = boxes.tobytes()
        if key != self._last_key:
            self._clean = tuple(self._render(side, boxes) for side in ("left", "right"))
            self._last_key = key
            self.renders += 1
        if self.noise_std <= 0:
            return tuple(cv2.convertScaleAbs(img) for img in self._clean)
        k = int(round(self.time / self.Ts)) if self.Ts > 0 else 0
        rng = np.random.default_rng([self.seed, k])
        bank = self._noise()
        H, W = self._clean[0].shape[:2]
        out = []
        for img in self._clean:
            b = int(rng.integers(len(bank)))
            dy, dx = (int(v) for v in rng.integers(0, _NOISE_PAD + 1, size=2))
            out.append(cv2.add(img, bank[b, dy:dy + H, dx:dx + W], dtype=cv2.CV_8U))
        return tuple(out)

    def render_ideal(self, objects):
        """The two clean float32 images (left, right) of `objects`, before noise and
        rounding (for tests and tools)."""
        if not hasattr(self, "_tables"):
            self.start()
        boxes = self._boxes(objects)
        return tuple(self._render(side, boxes) for side in ("left", "right"))

    def _boxes(self, objects):
        """The input as a checked (n, 8) float64 array."""
        arr = np.asarray(objects, dtype=float) if objects is not None else np.zeros((0, 8))
        if arr.size == 0:
            return np.zeros((0, 8))
        if arr.ndim != 2 or arr.shape[1] != 8:
            raise self.error(f"input 'objects' has shape {arr.shape}", hint=_ROW_HINT)
        bad = ~np.isfinite(arr).all(axis=1)
        if bad.any():
            raise self.error(f"input 'objects': row {int(np.argmax(bad))} is not finite",
                             hint=_ROW_HINT)
        small = (arr[:, 3:6] <= 0).any(axis=1)
        if small.any():
            i = int(np.argmax(small))
            raise self.error(f"input 'objects': row {i} has height, length, width "
                             f"{arr[i, 3]:g}, {arr[i, 4]:g}, {arr[i, 5]:g} mm",
                             hint=_ROW_HINT)
        top = self.table_z_mm + self.camera_height_mm
        high = arr[:, 2] >= top
        if high.any():
            i = int(np.argmax(high))
            raise self.error(f"input 'objects': row {i}'s top at Z = {arr[i, 2]:g} mm is not "
                             f"below the cameras (Z = {top:g} mm)",
                             hint="keep every box below the cameras' centres")
        return np.ascontiguousarray(arr)

    def _render(self, side, boxes):
        """The clean float32 image: the table, then each box composited in paint order.

        A box's layer (its coverage and premultiplied colour over its pixel box) depends
        on its row alone, so the layers of the rows the last frame had are reused (a
        held box moving over still ones redraws itself only); the new boxes' partly
        covered pixels are measured in one batch."""
        work = self._tables[side].copy()
        H, W = work.shape[:2]
        camera = self.camera_centre(side)
        solids = [box_geometry(row) for row in boxes]
        known = self._layers.get(side, {})
        layers, fresh, partial = {}, [], []
        for n, row in enumerate(boxes):
            key = row.tobytes()
            if key in known:
                layers[key] = known[key]
                continue
            corners, faces, normals = solids[n]
            px = self.project(corners, side)
            u0 = max(0, int(math.floor(px[:, 0].min() - 0.5)))
            u1 = min(W - 1, int(math.ceil(px[:, 0].max() + 0.5)))
            v0 = max(0, int(math.floor(px[:, 1].min() - 0.5)))
            v1 = min(H - 1, int(math.ceil(px[:, 1].max() + 0.5)))
            if u0 > u1 or v0 > v1:
                layers[key] = None  # outside the image
                continue
            centres = corners[faces].mean(axis=1)
            front = ((camera - centres) * normals).sum(axis=1) > 1e-9
            cov, cut = _coverage_parts(px[faces[front]], u0, v0, u1 - u0 + 1, v1 - v0 + 1)
            colors = self._shade(self._irradiance(centres[front], normals[front]))
            colors = colors[:, None] * np.asarray(self.object_color, dtype=float)
            fresh.append((key, cov, cut[:3], colors.astype(np.float32), u0, v0))
            partial.append(cut[3])
        if partial:
            areas = _clipped_area(np.concatenate([c[0] for c in partial]),
                                  np.concatenate([c[1] for c in partial]))
        start = 0
        for key, cov, (fs, ys, xs), colors, u0, v0 in fresh:
            cov[fs, ys, xs] = np.minimum(areas[start:start + len(fs)], 1.0)
            start += len(fs)
            alpha = np.minimum(cov.sum(axis=0), 1.0).astype(np.float32)
            premult = np.tensordot(cov.astype(np.float32), colors, axes=(0, 0))
            layers[key] = (1.0 - alpha[..., None], premult, u0, v0)
        self._layers[side] = layers
        for n in paint_order(solids, camera):
            layer = layers[boxes[n].tobytes()]
            if layer is not None:
                behind, premult, u0, v0 = layer
                h, w = premult.shape[:2]
                region = work[v0:v0 + h, u0:u0 + w]
                region *= behind
                region += premult
        return work

    # -- light ------------------------------------------------------------------------
    def _irradiance(self, points, normals):
        """E = sum_i P_i max(0, n.(L_i - p)) / |L_i - p|^3 at points (..., 3) with normals
        (..., 3) (or one for all): the Lambert term of point lights (the constant 1 / 4 pi
        left out: the exposure normalises it)."""
        e = np.zeros(np.shape(points)[:-1])
        for light in self.lights:
            to_light = np.asarray(light["position_mm"], dtype=float) - points
            dist = np.sqrt((to_light * to_light).sum(axis=-1))
            cosine = np.maximum((to_light * normals).sum(axis=-1), 0.0)
            e += light["power_w"] * cosine / dist ** 3
        return e

    def _reference_irradiance(self):
        below = np.array([self.center_mm[0], self.center_mm[1], self.table_z_mm])
        return float(self._irradiance(below, np.array([0.0, 0.0, 1.0])))

    def _shade(self, e):
        if self.ambient >= 1.0:
            return np.ones_like(e)
        return self.ambient + (1.0 - self.ambient) * e / self._e_ref

    def _table(self, side):
        """The table as the camera sees it without boxes (float32 H x W x 3)."""
        W, H = self.size
        u, v = np.meshgrid(np.arange(W, dtype=float), np.arange(H, dtype=float))
        points = self.back_project(np.stack([u, v], axis=-1), self.table_z_mm, side)
        shade = self._shade(self._irradiance(points, np.array([0.0, 0.0, 1.0])))
        table = np.asarray(self.table_color, dtype=np.float32)
        return (shade.astype(np.float32)[..., None] * table).astype(np.float32)

    def _noise(self):
        if self._noise_bank is None:
            W, H = self.size
            rng = np.random.default_rng([self.seed, 0x6E6F6973])
            bank = rng.standard_normal((2, H + _NOISE_PAD, W + _NOISE_PAD, 3),
                                       dtype=np.float32)
            bank *= np.float32(self.noise_std)
            self._noise_bank = bank
        return self._noise_bank


# -- boxes ---------------------------------------------------------------------------------
def box_geometry(row):
    """(corners (8, 3) mm, faces (6, 4) corner indices, outward normals (6, 3)) of an
    `objects` row, robot frame; corner k is at the (long, short, up) end given by the
    bits (k & 1, k >> 1 & 1, k >> 2 & 1)."""
    x, y, z_top, height, length, width, yaw = row[:7]
    a = math.radians(yaw)
    axes = np.array([[math.cos(a), math.sin(a), 0.0], [-math.sin(a), math.cos(a), 0.0],
                     [0.0, 0.0, 1.0]])
    local = (_CORNER_BITS - [0.5, 0.5, 1.0]) * [length, width, height]
    return np.array([x, y, z_top]) + local @ axes, _FACE_CORNERS, _FACE_NORMALS @ axes


def paint_order(solids, camera):
    """Indices of the boxes (box_geometry()) in drawing order for a camera at `camera`.

    Two disjoint convex boxes have a separating plane along one of their face normals
    (yaw-only boxes: the vertical and each box's two horizontal axes); the box on the
    camera's side of it can hide the other, never the reverse, so it is drawn later.
    Boxes with no separating plane (intersecting) and cycles fall back on the distance
    from the camera to the box's centre, farthest first."""
    n = len(solids)
    if n < 2:
        return list(range(n))
    corners = np.array([solid[0] for solid in solids])  # (n, 8, 3)
    dist = np.linalg.norm(corners.mean(axis=1) - camera, axis=1)
    axes = np.array([solid[2][[0, 2, 4]] for solid in solids]).reshape(-1, 3)  # 3 a box
    proj = corners @ axes.T  # (n, 8, 3n): each box along every box's axes
    lo, hi, at_camera = proj.min(axis=1), proj.max(axis=1), axes @ camera
    own = np.repeat(np.eye(n, dtype=bool), 3, axis=1)  # (n, 3n): box i's own axes
    pair_axes = own[:, None, :] | own[None, :, :]  # (n, n, 3n)
    i_first = (hi[:, None, :] <= lo[None, :, :]) & pair_axes  # i, then j, along the axis
    j_first = (hi[None, :, :] <= lo[:, None, :]) & pair_axes
    middle = np.where(i_first, (hi[:, None, :] + lo[None, :, :]) / 2.0,
                      (hi[None, :, :] + lo[:, None, :]) / 2.0)
    # the camera beyond the plane on j's side makes j the nearer (drawn later)
    j_nearer = np.where(i_first, at_camera > middle, at_camera < middle)
    separated = i_first | j_first
    first_axis = np.argmax(separated, axis=2)
    found = np.take_along_axis(separated, first_axis[..., None], axis=2)[..., 0]
    by_plane = np.take_along_axis(j_nearer, first_axis[..., None], axis=2)[..., 0]
    later = np.where(found, by_plane, dist[None, :] < dist[:, None])  # [i, j]: j after i
    np.fill_diagonal(later, False)
    waiting = later.sum(axis=0)  # how many boxes must be drawn before each
    order, done = [], np.zeros(n, dtype=bool)
    while len(order) < n:
        ready = np.nonzero(~done & (waiting == 0))[0]
        if len(ready) == 0:  # a cycle: take the farthest of what is left
            ready = np.nonzero(~done)[0]
        i = int(ready[np.argmax(dist[ready])])
        order.append(i)
        done[i] = True
        waiting -= later[i]
    return order


# -- exact coverage ---------------------------------------------------------------------
def polygon_coverage(polygons, u0, v0, w, h):
    """The exact area of each pixel of the box u0 .. u0 + w - 1, v0 .. v0 + h - 1 that
    each convex polygon covers: polygons (F, k, 2) [u, v] (either orientation; pixel
    (u, v) is the square [u - 0.5, u + 0.5] x [v - 0.5, v + 0.5]) -> (F, h, w) float64 in
    [0, 1].

    A pixel wholly inside every edge's half-plane counts 1, one wholly outside any of
    them 0 (tested by its centre's distance to the edge's line against the square's
    half extent along the edge's normal); the rest are measured by _clipped_area."""
    cov, (fs, ys, xs, (px, py)) = _coverage_parts(polygons, u0, v0, w, h)
    if len(fs):
        cov[fs, ys, xs] = np.minimum(_clipped_area(px, py), 1.0)
    return cov


def _coverage_parts(polygons, u0, v0, w, h):
    """polygon_coverage() with the partly covered pixels left at 0: (coverage, (face,
    row, column indices of those pixels, (their polygons' u, v relative to the pixel's
    centre, each (N, k))))."""
    poly = np.array(polygons, dtype=float).reshape(-1, np.shape(polygons)[-2], 2)
    nxt = poly[:, _next(poly.shape[1])]
    area2 = (poly[..., 0] * nxt[..., 1] - nxt[..., 0] * poly[..., 1]).sum(axis=1)
    flip = area2 < 0
    poly[flip] = poly[flip, ::-1]
    nxt = poly[:, _next(poly.shape[1])]
    edge = nxt - poly
    length = np.hypot(edge[..., 0], edge[..., 1])
    live = length > 1e-12  # a repeated vertex's edge bounds nothing
    safe = np.where(live, length, 1.0)
    nu, nv = edge[..., 1] / safe * live, -edge[..., 0] / safe * live  # outward normals
    offset = np.where(live, nu * poly[..., 0] + nv * poly[..., 1], 1.0)
    reach = (np.abs(nu) + np.abs(nv))[..., None, None] / 2.0
    us = u0 + np.arange(w, dtype=float)
    vs = v0 + np.arange(h, dtype=float)
    d = (nu[..., None, None] * us[None, None, None, :] + nv[..., None, None] *
         vs[None, None, :, None] - offset[..., None, None])  # (F, k, h, w), > 0 outside
    flat = np.abs(area2) < 1e-12
    inside = (d <= -reach).all(axis=1) & ~flat[:, None, None]
    outside = (d >= reach).any(axis=1) | flat[:, None, None]
    fs, ys, xs = np.nonzero(~inside & ~outside)
    px = poly[fs, :, 0] - us[xs][:, None]  # pixel-centred: the square is +-0.5
    py = poly[fs, :, 1] - vs[ys][:, None]
    return inside.astype(float), (fs, ys, xs, (px, py))


@functools.lru_cache(maxsize=None)
def _next(k):
    """Indices of each vertex's successor around a k-gon."""
    return np.roll(np.arange(k), -1)


def _clipped_area(px, py):
    """Areas of the polygons (N, k) (vertices relative to the pixel's centre) inside the
    pixel's square [-0.5, 0.5]^2, exactly.

    Along a row y of the square a simple polygon's chords are intervals [x_in, x_out],
    whose overlap with the square is g(x_out) - g(x_in), g(x) = clip(x, -0.5, 0.5) + 0.5;
    so the area is the sum over the edges of the signed integral of g(x(y)) dy over the
    part of the edge inside the band |y| <= 0.5 (Green's theorem with g for x). With
    G' = g (G = 0, (x + 0.5)^2 / 2, x below, across, above the square), an edge from x0
    to x1 over dy contributes dy (G(x1) - G(x0)) / (x1 - x0), or dy g(x0) when it is
    vertical."""
    nxt = _next(px.shape[1])
    xa, ya, xb, yb = px, py, px[:, nxt], py[:, nxt]
    ya_in, yb_in = np.clip(ya, -0.5, 0.5), np.clip(yb, -0.5, 0.5)
    dy = yb - ya
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = np.where(dy != 0, (xb - xa) / dy, 0.0)
    x0 = xa + (ya_in - ya) * slope
    x1 = xa + (yb_in - ya) * slope
    dx = x1 - x0
    steep = np.abs(dx) > 1e-9
    with np.errstate(divide="ignore", invalid="ignore"):
        mean_g = np.where(steep, (_G(x1) - _G(x0)) / np.where(steep, dx, 1.0),
                          np.clip((x0 + x1) / 2.0, -0.5, 0.5) + 0.5)
    return np.abs((mean_g * (yb_in - ya_in)).sum(axis=1))


def _G(x):
    """The antiderivative of clip(x, -0.5, 0.5) + 0.5 that is 0 below -0.5."""
    inside = np.clip(x, -0.5, 0.5) + 0.5
    return np.where(x > 0.5, x, inside * inside / 2.0)
