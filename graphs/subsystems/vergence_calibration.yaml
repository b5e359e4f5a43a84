servolink: 1
name: vergence_calibration
description: >
  Self-calibration of the camera distance (Seed 000, Sec. III-C, Eq. 6): with the object
  on the midline, the ultrasonic ranger gives its distance z, so L_c = z (cot t1 + cot
  t2). The ranger reads to the object's near surface, so z = reading + radius_m. Every
  frame in which the cameras are locked on the object and the reading is valid and
  steady (within steady_m of the previous frame's: the object is not being moved, so
  the averaged angles belong to this reading) adds one sample; lc_m is their mean (0
  before the first). Placing the object at several
  distances in turn gives the one reliable value the paper asks for.
inputs: [cot_sum, locked, sonar_m, sonar_valid]
outputs: [lc_m, samples]
parameters:
  radius_m: 0.03            # the object's radius
  steady_m: 0.002           # largest change of the reading from frame to frame: still
blocks:
  mean:
    type: StateChart
    params:
      input_data: [s, locked, sonar_m, sonar_valid]
      output_data: {lc_m: 0.0, samples: 0.0}
      local_data: {total: 0.0, radius: $radius_m, steady: $steady_m, last_m: -1.0, use: 0.0}
      default: COLLECT
      chart:
        COLLECT:
          during: >-
            use = locked and sonar_valid and abs(sonar_m - last_m) <= steady;
            last_m = sonar_m;
            total = total + (sonar_m + radius) * s if use else total;
            samples = samples + 1 if use else samples;
            lc_m = total / samples if samples > 0 else 0
links:
  - cot_sum -> mean.s
  - locked -> mean.locked
  - sonar_m -> mean.sonar_m
  - sonar_valid -> mean.sonar_valid
  - mean.lc_m -> lc_m
  - mean.samples -> samples
