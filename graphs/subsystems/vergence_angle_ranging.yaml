servolink: 1
name: vergence_angle_ranging
description: >
  Distance from the two servo angles (Seed 000, Eq. 1-5): z = L_c / (cot t1 + cot t2),
  with t2 the left servo's angle and t1 = 180 deg - t1' for the right servo's angle t1'
  (each the angle between the baseline and that camera's line of sight). The angles are
  first steadied by a moving average. Near the singular geometry (both angles near 90
  deg, the lines of sight nearly parallel) cot t1 + cot t2 vanishes: below L_c /
  max_range_m the reading is refused (valid 0, z NaN), never divided; so is any reading
  while the cameras are not locked on the object.
inputs: [left_deg, right_deg, locked]
outputs: [z_m, valid, cot_sum]
parameters:
  Lc_m: 0.2                 # camera distance L_c (calibrated: graphs' Lc_m)
  max_range_m: 3.0          # farther readings are refused (cot sum below L_c / this)
  window: 10                # moving average of the angles (frames)
blocks:
  smooth_l: {type: MovingAverage, params: {window: $window}}
  smooth_r: {type: MovingAverage, params: {window: $window}}
  cotangents:
    type: Fcn
    params: {input_names: [t2_deg, t1p_deg],
             expression: "cot(t2_deg * pi / 180) + cot((180 - t1p_deg) * pi / 180)"}
  ok:
    type: Fcn
    params: {input_names: [s, locked], constants: {Lc: $Lc_m, zmax: $max_range_m},
             expression: "s > Lc / zmax and locked > 0"}
  range:
    type: Fcn
    params: {input_names: [s, ok], constants: {Lc: $Lc_m},
             expression: "Lc / s if ok else nan"}
links:
  - left_deg -> smooth_l.u
  - right_deg -> smooth_r.u
  - smooth_l.y -> cotangents.t2_deg
  - smooth_r.y -> cotangents.t1p_deg
  - cotangents.y -> ok.s, range.s, cot_sum
  - locked -> ok.locked
  - ok.y -> range.ok, valid
  - range.y -> z_m
