import math

import numpy as np
from servolink.blocks.sim.table_world import (COLUMNS as OBJECT_COLUMNS, GRASP_FAILED,
                                              IN_GRIPPER, PLACED, fold_deg_180,
                                              grasp_roll_deg, roll_error_deg)
from servolink.runtime.api.block import Block, In
from servolink.runtime.api.params import Param

from ._report import report_at_stop

POSE = (("x", "mm"), ("y", "mm"), ("z_top", "mm"), ("roll", "deg"))
COLUMNS = (["object", "detection"]
           + [f"{kind}_{axis}_{unit}" for kind in ("true", "est", "err") for axis, unit in POSE]
           + ["final_x_mm", "final_y_mm", "final_z_top_mm", "target_x_mm", "target_y_mm",
              "place_err_mm", "picked", "placed", "status"])
_WIDE = len(OBJECT_COLUMNS)
_X, _Y, _Z_TOP, _YAW = (OBJECT_COLUMNS.index(c) for c in ("x_mm", "y_mm", "z_top_mm", "yaw_deg"))


class PickReport(Block):
    """The table of a pick-and-place run: each object's true and estimated pose, and
    whether it ended where it was to go; printed at the end of the run.

    The estimates are `poses` (one [X, Y, Z_top, roll] row per detected object, in
    detection order: detection 1 is the first row; NaN rows ignored) at the first tick
    `latch` is 1, and the true poses are the world's `objects` at that same tick. Each
    true object is paired with the nearest estimate in XY within match_mm (each estimate
    used once, nearest pairs first). Its true roll is the one that grasps it, r = 18 -
    (yaw + 90), folded to (-90, 90] like the estimate's; the roll error is folded too (a
    box is the same turned half a turn; a square, a quarter turn). places_mm are the
    places objects are to go to (a tray), in any order: the order objects are picked in
    is the sequence's, and a tag order can change between two frames for objects whose
    first columns are within a pixel. At the end the world's last `objects` and `states`
    say where each object is: it is picked if it was ever held; each released object
    (state 2) is given the place nearest to it that no released object is nearer to
    (nearest pairs first), and it is placed if it lies within place_tolerance_mm of that
    place in XY (with no places_mm, any release counts; with more released objects than
    places, the ones left over are off target).
    The printed table (and the `csv` file, rewritten at every run's end) has one row per
    true object, in the world's order (object 1 is its first row), and the summary
    "picked and placed k of n".

        report: {type: PickReport, params: {places_mm: [[100, 600], [150, 600]],
                 csv: out/pick.csv}}
    """

    inputs = (In("poses", "array", doc="estimated [X, Y, Z_top, roll] per detected object "
                                        "(n x 4, mm and deg), in detection order"),
              In("latch", "scalar", doc="1 at the tick whose poses are the estimates (the "
                                        "first such tick counts)"),
              In("objects", "array", doc="the world's objects (n x 8, TableWorld's)"),
              In("states", "vector", doc="the world's object states (TableWorld's)"))
    states = ("estimates", "truth", "final", "final_states", "ever_held")
    places_mm = Param("list", [], items=Param("vector", length=2, units="mm"),
                      doc="[X, Y] of each place objects are to go to (any order)")
    place_tolerance_mm = Param("float", 10.0, min=0.0, units="mm",
                               doc="largest XY distance from its target of a placed object")
    match_mm = Param("float", 50.0, min=0.0, strict_min=True, units="mm",
                     doc="largest XY distance of an estimate from the object it is paired with")
    csv = Param("str", "", doc="also write the table to this CSV file (empty: do not)")
    quiet = Param("bool", False, doc="do not print the table (still written to csv)")

    def start(self):
        self.estimates = None
        self.truth = None
        self.final = np.zeros((0, _WIDE))
        self.final_states = np.zeros(0, dtype=np.int64)
        self.ever_held = np.zeros(0, dtype=bool)

    def output(self, poses, latch, objects, states):
        return None

    def update(self, poses, latch, objects, states):
        world = np.asarray(objects, dtype=float).reshape(-1, _WIDE)
        codes = np.asarray(states).astype(np.int64).reshape(-1)
        if len(codes) != len(world):
            raise self.error(f"inputs 'objects' ({len(world)} rows) and 'states' "
                             f"({len(codes)} values) disagree at t = {self.time:g} s",
                             hint="connect both from the same TableWorld")
        if len(self.ever_held) != len(world):
            self.ever_held = np.zeros(len(world), dtype=bool)
        self.ever_held = self.ever_held | (codes == IN_GRIPPER)
        if self.estimates is None and float(latch) >= 0.5:
            self.estimates = np.array(poses, dtype=float).reshape(-1, len(POSE))
            self.truth = world.copy()
        self.final, self.final_states = world.copy(), codes.copy()

    # -- the table ---------------------------------------------------------------------
    def pairs(self) -> dict[int, int]:
        """{true object row: estimate row}, nearest pairs first, within match_mm."""
        if self.estimates is None or not len(self.truth) or not len(self.estimates):
            return {}
        est = self.estimates
        distance = np.hypot(self.truth[:, None, _X] - est[None, :, 0],
                            self.truth[:, None, _Y] - est[None, :, 1])
        distance[:, ~np.isfinite(est).all(axis=1)] = np.inf
        paired, used = {}, set()
        for flat in np.argsort(distance, axis=None, kind="stable"):
            i, j = divmod(int(flat), distance.shape[1])
            if i in paired or j in used or not distance[i, j] <= self.match_mm:
                continue
            paired[i] = j
            used.add(j)
        return paired

    def places_taken(self) -> dict[int, tuple[float, float]]:
        """{object index: the place it was given}: released objects and places paired
        nearest first, each once."""
        released = [i for i, state in enumerate(self.final_states) if int(state) == PLACED
                    and i < len(self.final)]
        candidates = sorted((math.hypot(self.final[i][_X] - p[0], self.final[i][_Y] - p[1]), i, k)
                            for i in released for k, p in enumerate(self.places_mm))
        given, used = {}, set()
        for _distance, i, k in candidates:
            if i not in given and k not in used:
                given[i] = (float(self.places_mm[k][0]), float(self.places_mm[k][1]))
                used.add(k)
        return given

    def rows(self) -> list[dict]:
        """One row per true object: truth, estimate, errors, where it ended, status."""
        truth = self.truth if self.truth is not None else self.final
        paired = self.pairs()
        places = self.places_taken()
        rows = []
        for i, true_row in enumerate(truth):
            true = [true_row[_X], true_row[_Y], true_row[_Z_TOP], grasp_roll_deg(true_row[_YAW])]
            j = paired.get(i)
            est = list(self.estimates[j]) if j is not None else [math.nan] * len(POSE)
            est[3] = fold_deg_180(est[3]) if j is not None else math.nan
            err = [e - t for e, t in zip(est[:3], true[:3])] + [
                roll_error_deg(est[3], true_row) if j is not None else math.nan]
            row = {"object": i + 1, "detection": j + 1 if j is not None else 0}
            for kind, values in (("true", true), ("est", est), ("err", err)):
                for (axis, unit), value in zip(POSE, values):
                    row[f"{kind}_{axis}_{unit}"] = float(value)
            final = self.final[i] if i < len(self.final) else np.full(_WIDE, math.nan)
            row["final_x_mm"], row["final_y_mm"], row["final_z_top_mm"] = (
                float(final[_X]), float(final[_Y]), float(final[_Z_TOP]))
            target = places.get(i, (math.nan, math.nan))
            row["target_x_mm"], row["target_y_mm"] = float(target[0]), float(target[1])
            row["place_err_mm"] = float(math.hypot(final[_X] - target[0],
                                                   final[_Y] - target[1]))
            state = int(self.final_states[i]) if i < len(self.final_states) else 0
            held = bool(self.ever_held[i]) if i < len(self.ever_held) else False
            on_target = not self.places_mm or (
                i in places and row["place_err_mm"] <= self.place_tolerance_mm)
            row["picked"] = int(held or state == PLACED)
            row["placed"] = int(state == PLACED and on_target)
            row["status"] = {PLACED: "placed" if on_target else "off target",
                             IN_GRIPPER: "held",
                             GRASP_FAILED: "grasp failed"}.get(state, "not picked")
            rows.append(row)
        return rows

    def summary(self, rows: list[dict]) -> str:
        text = f"picked and placed {sum(r['placed'] for r in rows)} of {len(rows)}"
        if self.estimates is None:
            return text + " (no estimates latched)"
        spare = int(np.isfinite(self.estimates).all(axis=1).sum()) - len(self.pairs())
        return text + (f" ({spare} detection{'s' if spare != 1 else ''} matched no object)"
                       if spare else "")

    def table(self) -> str:
        def numbers(values, form):
            blank = "-".rjust(len(format(0.0, form)))
            return " ".join(blank if math.isnan(v) else format(v, form) for v in values)

        # (heading, width): a pose group is four 7-wide numbers, a position two
        groups = (("true X, Y, Z_top (mm), roll", 31), ("estimated", 31),
                  ("error", 31), ("final X, Y", 15), ("target X, Y", 15),
                  ("off (mm)", 8))
        lines = ["object det  " + "   ".join(h.ljust(w) for h, w in groups) + "  status"]
        rows = self.rows()
        if not rows:
            lines.append("     -  no object in the world")
        for r in rows:
            true, est, err = ([r[f"{kind}_{axis}_{unit}"] for axis, unit in POSE]
                              for kind in ("true", "est", "err"))
            cells = (numbers(true, "7.1f"), numbers(est, "7.1f"), numbers(err, "+7.1f"),
                     numbers([r["final_x_mm"], r["final_y_mm"]], "7.1f"),
                     numbers([r["target_x_mm"], r["target_y_mm"]], "7.1f"),
                     numbers([r["place_err_mm"]], "8.1f"))
            lines.append(f"{r['object']:>6} {r['detection'] or '-':>3}  "
                         + "   ".join(cells) + "  " + r["status"])
        lines.append(self.summary(rows))
        return "\n".join(lines)

    def stop(self):
        report_at_stop(self, COLUMNS)
