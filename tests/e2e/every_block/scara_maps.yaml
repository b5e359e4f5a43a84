# The SCARA mapping blocks (issue 17): PiecewiseMap and LateralStereo, on the inputs of
# tests/e2e/test_fmu_all_blocks.py (e: a sine with a step, in [-2, 3.5]; den: a positive
# sine in [0.5, 2.5]). u = 80 e runs over both segments (the left one's X in u, Y in X;
# the right one's Y in the row v = 100 den), whose boxes cover the plane, so no output is
# NaN (the FMU test compares with ==). The right camera sees the object d = 100 den to
# the right: d in [50, 250] px, so Z runs from the clamp at -220 through the heights
# between to the clamp at 0.
outputs: [o_pm_x, o_pm_y, o_pm_seg, o_ls_z, o_ls_d, o_ls_lim]
blocks:
  pm_u: {type: Gain, params: {k: 80.0}}
  pm_v: {type: Gain, params: {k: 100.0}}
  ls_right: {type: Sum}
  pm_map: {type: PiecewiseMap, params: {
      boxes: [[-.inf, 100.0, -.inf, .inf], [100.0, .inf, -.inf, .inf]],
      x_coefficients: [[-2.8282904, 676.89183], [1.5e-4, -2.83, 677.2]],
      y_coefficients: [[5.203e-4, -0.5636046, 604.126309], [0.98, 101.5]],
      y_variable: [x, v]}}
  ls_height: {type: LateralStereo}
links:
  - e -> pm_u.u
  - den -> pm_v.u
  - pm_u.y -> pm_map.u, ls_right.u1, ls_height.x_left
  - pm_v.y -> pm_map.v, ls_right.u2
  - ls_right.y -> ls_height.x_right
  - pm_map.x -> o_pm_x
  - pm_map.y -> o_pm_y
  - pm_map.segment -> o_pm_seg
  - ls_height.z -> o_ls_z
  - ls_height.disparity -> o_ls_d
  - ls_height.limited -> o_ls_lim
