# IBVS (issue 18), on the inputs of tests/e2e/test_fmu_all_blocks.py (e: a sine with a
# step, in [-2, 3.5]; den: a positive sine in [0.5, 2.5]; lim: 5, then 2): one point s =
# (0.1 e, 0.1 den) at depth den, to s* = (0.1 den, -0.05 lim) at depth lim, with L the
# mean of both and the adaptive gain. Only the outputs that are bit-identical in C reach
# outports: e (its largest element), e_norm, L (its smallest element) and valid. The twist v goes through the C code's own SVD and
# matches to 1e-12 relative, not bit for bit: tests/unit/codegen/test_ibvs_emitter.py
# compares it (docs/codegen.md, "Where C and Python are not bit-identical").
outputs: [o_ib_e_max, o_ib_e_norm, o_ib_l_min, o_ib_valid]
blocks:
  ib_x: {type: Gain, params: {k: 0.1}}
  ib_y: {type: Gain, params: {k: 0.1}}
  ib_ys: {type: Gain, params: {k: -0.05}}
  ib_s: {type: Mux, params: {count: 2}}
  ib_s_star: {type: Mux, params: {count: 2}}
  ib_servo: {type: IBVS, params: {n_points: 1, interaction: mean, gain: adaptive,
                                  lambda_0: 4.0, lambda_inf: 0.4, slope_0: 30.0}}
  ib_e_max: {type: MinMax, params: {function: max, count: 1}}
  ib_l_min: {type: MinMax, params: {function: min, count: 1}}
links:
  - e -> ib_x.u
  - den -> ib_y.u
  - lim -> ib_ys.u
  - ib_x.y -> ib_s.u1
  - ib_y.y -> ib_s.u2, ib_s_star.u1
  - ib_ys.y -> ib_s_star.u2
  - ib_s.y -> ib_servo.s
  - ib_s_star.y -> ib_servo.s_star
  - den -> ib_servo.Z
  - lim -> ib_servo.Z_star
  - ib_servo.e -> ib_e_max.u
  - ib_servo.L -> ib_l_min.u
  - ib_servo.e_norm -> o_ib_e_norm
  - ib_servo.valid -> o_ib_valid
  - ib_e_max.y -> o_ib_e_max
  - ib_l_min.y -> o_ib_l_min
