import math

import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param

PREDICTIONS = ("none", "constant_velocity")


def clockwise_order(points, start_deg: float) -> list[int]:
    """Indices of points (k x 2, [u, v] px) clockwise on screen around their mean: by the
    angle atan2(v - v_mean, u - u_mean) (v points down, so it grows clockwise as seen),
    counted from start_deg; a point exactly at start_deg comes first. Stable on ties."""
    cu = sum(float(p[0]) for p in points) / len(points)
    cv = sum(float(p[1]) for p in points) / len(points)
    turned = [(math.degrees(math.atan2(float(p[1]) - cv, float(p[0]) - cu)) - start_deg)
              % 360.0 for p in points]
    return sorted(range(len(points)), key=turned.__getitem__)


def gated_matching(predicted, blobs, gate: float) -> list[int]:
    """The one-to-one matching of predictions (k x 2) to blobs (m x 2) within `gate`:
    the most pairs, and of those the least sum of Euclidean distances; exact (a depth-first
    search over each prediction's blobs within the gate, nearest first, pruned by the best
    so far). Ties go to the first found: predictions in their order, nearer blobs first,
    "no blob" last. Returns, per prediction, its blob's index or -1."""
    candidates = []
    for pu, pv in predicted:
        near = [(math.hypot(float(bu) - pu, float(bv) - pv), j)
                for j, (bu, bv) in enumerate(blobs)]
        candidates.append(sorted((d, j) for d, j in near if d <= gate))
    reachable_after = [0] * (len(candidates) + 1)  # predictions i.. with some blob in gate
    for i in range(len(candidates) - 1, -1, -1):
        reachable_after[i] = reachable_after[i + 1] + (1 if candidates[i] else 0)
    best = {"pairs": -1, "distance": math.inf, "choice": [-1] * len(candidates)}
    choice = [-1] * len(candidates)
    claimed = set()

    def search(i: int, pairs: int, distance: float) -> None:
        most = pairs + reachable_after[i]
        if most < best["pairs"] or most == best["pairs"] and distance >= best["distance"]:
            return
        if i == len(candidates):
            best.update(pairs=pairs, distance=distance, choice=list(choice))
            return
        for d, j in candidates[i]:
            if j not in claimed:
                claimed.add(j)
                choice[i] = j
                search(i + 1, pairs + 1, distance + d)
                claimed.discard(j)
        choice[i] = -1
        search(i + 1, pairs, distance)

    search(0, 0, 0.0)
    return best["choice"]


class PointTracker(Block):
    """Follow n dots from frame to frame and keep their identity: the blobs of each frame
    are matched to where each dot is expected, as ViSP's vpDot2 tracks each dot near its
    last position.

    Identity. With `initial` (n [u, v] guesses, such as the clicks of ViSP's
    initTracking) dot i is the blob matched to guess i (the guesses stand for positions
    not yet found). Without it the first frame with exactly n blobs fixes the identity:
    clockwise on screen around the blobs' mean, by the angle atan2(v - v_mean, u -
    u_mean) counted from `order_start_deg` (docs/vision-conventions.md, "Tracked
    points"). The default, -150 deg (15 deg before the up-left diagonal), puts the four
    points of the visual-servoing review's target in ViSP's order (top-left, top-right,
    bottom-right, bottom-left when upright) from upright to turned 75 deg clockwise on
    screen: the desired view and the start of servoSimuFourPoints2DCamVelocity (53 deg)
    both. Frames before that give no points. The identity, once fixed, is kept for the
    run.

    Matching, per frame. Each dot's prediction is its last position (prediction: none),
    or its last position plus its velocity (px per tick, from its last two finds) times
    the ticks since it was found (constant_velocity: a lost dot coasts). A blob within
    gate_px of a prediction may be that dot. The dots found in the previous frame are
    matched first, then the lost ones (and those not yet found) to the blobs no tracked
    dot claimed: a lost dot is found again when such a blob comes within gate_px of its
    prediction. Each of the two matchings is exact and one-to-one: the most pairs, then
    the least sum of distances (a depth-first search, n_points <= 8; ties to the lower dot
    index and the nearer blob). Blobs matched to no dot (spurious ones) are ignored.

    Outputs: points, n x 2 in identity order, the position of this frame for a found
    dot; a lost dot's row holds its last found position (NaN before it is first found),
    so a servo law keeps a bounded feature: read `lost` to know which rows are fresh.
    count: the dots found this frame; acquired: every dot found at least once.

    Sample time: inherited. Feedthrough: centroids.

        dots: {type: PointTracker, params: {n_points: 4, gate_px: 20,
                                             prediction: constant_velocity}}
    """

    inputs = (In("centroids", "array",
                 doc="M x 2 [u, v] px blob centroids of this frame, any order"),)
    states = ("identified", "last", "velocity", "ticks_since_found", "found_last",
              "ever_found")
    n_points = Param("int", 4, min=1, max=8, doc="number of dots tracked")
    gate_px = Param("float", 20.0, min=0.0, strict_min=True, units="px", tunable=True,
                    doc="largest distance from a dot's prediction to a blob that is that dot")
    prediction = Param("choice", "none", choices=PREDICTIONS,
                       doc="where a dot is expected: its last position, or moved on at its "
                           "last velocity")
    initial = Param("matrix", None, units="px",
                    doc="n [u, v] guesses, dot i nearest guess i (default: the first frame "
                        "with n blobs, clockwise)")
    order_start_deg = Param("float", -150.0, min=-180.0, max=180.0, units="deg",
                            doc="without initial: the direction around the blobs' mean "
                                "(clockwise on screen from +u) where dot 0 is looked for")

    def check(self):
        if self.initial is not None and self.initial.shape != (self.n_points, 2):
            raise self.error(f"{self.initial.shape[0]} x {self.initial.shape[1]} guesses "
                             f"for {self.n_points} points", param="initial",
                             hint=f"{self.n_points} rows [u, v] (px), one per dot, or leave "
                                  "initial out")

    def output_ports(self):
        n = self.n_points
        return (Out("points", "array", initial=np.full((n, 2), math.nan),
                    doc=f"{n} x 2 [u, v] px in identity order; a lost dot's last position "
                        "(NaN before it is found)"),
                Out("lost", "vector", initial=np.ones(n, bool),
                    doc=f"({n},) true where the dot was not found this frame"),
                Out("count", "scalar", dtype="int", doc="dots found this frame"),
                Out("acquired", "scalar", dtype="bool",
                    doc="every dot was found at least once"))

    def start(self):
        n = self.n_points
        self.identified = self.initial is not None
        self.last = np.full((n, 2), math.nan) if self.initial is None else \
            np.array(self.initial, dtype=float)
        self.velocity = np.zeros((n, 2))
        self.ticks_since_found = np.ones(n, dtype=int)
        self.found_last = np.zeros(n, bool)
        self.ever_found = np.zeros(n, bool)
        self._next = None

    def _blobs(self, centroids) -> np.ndarray:
        c = np.asarray(centroids, dtype=float)
        if c.size == 0:
            return np.zeros((0, 2))
        if c.ndim == 1 and c.size == 2:
            c = c.reshape(1, 2)
        if c.ndim != 2 or c.shape[1] != 2:
            raise self.error(f"input 'centroids' must be M x 2 [u, v] px, got shape "
                             f"{c.shape}", hint="BlobAnalysis's centroids output")
        return c[np.isfinite(c).all(axis=1)]  # a row without a position is no blob

    def _track(self, centroids) -> dict:
        """The state after this frame (the current state is left as it is)."""
        n = self.n_points
        blobs = self._blobs(centroids)
        found = np.full(n, -1)
        if not self.identified:
            if len(blobs) != n:
                return {"identified": False}
            return {"identified": True,
                    "last": blobs[clockwise_order(blobs, self.order_start_deg)],
                    "velocity": np.zeros((n, 2)), "ticks_since_found": np.ones(n, int),
                    "found_last": np.ones(n, bool), "ever_found": np.ones(n, bool)}
        predicted = self.last
        if self.prediction == "constant_velocity":
            predicted = self.last + self.velocity * self.ticks_since_found[:, None]
        claimed = np.zeros(len(blobs), bool)
        for group in (np.flatnonzero(self.found_last), np.flatnonzero(~self.found_last)):
            free = np.flatnonzero(~claimed)
            choice = gated_matching(predicted[group], blobs[free], self.gate_px)
            for dot, j in zip(group, choice):
                if j >= 0:
                    found[dot] = free[j]
                    claimed[free[j]] = True
        hit = found >= 0
        last = self.last.copy()
        velocity = self.velocity.copy()
        moved = hit & self.ever_found
        if self.prediction == "constant_velocity":
            velocity[moved] = (blobs[found[moved]] - self.last[moved]) / \
                self.ticks_since_found[moved, None]
        velocity[hit & ~self.ever_found] = 0.0
        last[hit] = blobs[found[hit]]
        return {"identified": True, "last": last, "velocity": velocity,
                "ticks_since_found": np.where(hit, 1, self.ticks_since_found + 1),
                "found_last": hit, "ever_found": self.ever_found | hit}

    def output(self, centroids):
        self._next = nxt = self._track(centroids)
        n = self.n_points
        if not nxt["identified"]:
            return np.full((n, 2), math.nan), np.ones(n, bool), 0, False
        ever = nxt["ever_found"]
        points = np.where(ever[:, None], nxt["last"], math.nan)
        lost = ~nxt["found_last"]
        return points, lost, int(n - lost.sum()), bool(ever.all())

    def update(self, centroids):
        nxt = self._next if self._next is not None else self._track(centroids)
        self._next = None
        if nxt["identified"]:
            for name in self.states:
                setattr(self, name, nxt[name])
