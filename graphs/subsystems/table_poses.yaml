servolink: 1
name: table_poses
description: >
  The objects' poses for the robot from the lateral stereo pair (seed 004, Sec. 4;
  docs/scara.md), elementwise over the objects of the left image. Height: the lateral
  model, Z = t0 + f (1 - dx / (dx + d)) (Eq. 7), d = x_left - x_right of each object's
  match. Position: the work-space segment maps (Eq. 1 and 2 per segment, X in the
  column, Y in the row here) read the centroid of the rig's midpoint, u = x_left - d / 2,
  brought down to the table by the perspective factor d_table / d about the image centre
  (the top of a tall box is nearer the cameras, so it shows farther from the centre; the
  paper keeps this error small with small segments, this removes it). d_table, the
  disparity of the table itself, is the lateral model at the table's Z. Roll: Eq. 10,
  r = -theta + roll_offset_deg, theta the short side's image angle (an orientation of
  the long axis plus short_axis_deg), folded into (-90, 90].
inputs: [centroids, disparity, angles]
outputs: [poses, limited, segment]
parameters:
  dx_px: 103                      # the lateral model's dx (Eq. 6), px
  t0: -1946.6                     # Eq. 9's T0 and F, mm (servolink fit)
  f: 3640.9
  z_min: -220                     # never below (the paper): the table is at -249
  table_z: -249
  cx: 175.5                       # the image centre, px ((W - 1) / 2, (H - 1) / 2)
  cy: 143.5
  boxes: [[0, 351, 0, 287]]       # the work-space segments in (u, v) at the table, px
  x_coefficients: [[-2.8282904, 676.89183]]   # per segment, X(u) (Eq. 1)
  y_coefficients: [[2.6, -373.1]]             # per segment, Y(v)
  roll_offset_deg: 18             # Eq. 10
  short_axis_deg: 90              # angles are long axes (BlobAnalysis orientations)
  angle_unit_deg: 57.29577951308232   # rad -> deg (orientations); 1 for contour_angles
blocks:
  uv: {type: Columns, params: {count: 2}}
  x_right: {type: Sum, params: {signs: "+-"}}
  height:
    type: LateralStereo
    params: {disparity: left_minus_right, dx_px: $dx_px, t0: $t0, f: $f, z_min: $z_min}
  table_disparity:
    type: Constant
    params: {value: "$dx_px * ($table_z - $t0) / ($f - $table_z + $t0)"}
  scale: {type: Product, params: {ops: "*/"}}
  half_disparity: {type: Gain, params: {k: 0.5}}
  u_mid: {type: Sum, params: {signs: "+-"}}
  centre_u: {type: Constant, params: {value: $cx}}
  centre_v: {type: Constant, params: {value: $cy}}
  du: {type: Sum, params: {signs: "+-"}}
  du_table: {type: Product, params: {ops: "**"}}
  u_table: {type: Sum, params: {signs: "++"}}
  dv: {type: Sum, params: {signs: "+-"}}
  dv_table: {type: Product, params: {ops: "**"}}
  v_table: {type: Sum, params: {signs: "++"}}
  to_robot:
    type: PiecewiseMap
    params: {boxes: $boxes, x_coefficients: $x_coefficients,
             y_coefficients: $y_coefficients, y_variable: v}
  roll_shift: {type: Constant, params: {value: "90 - $roll_offset_deg + $short_axis_deg"}}
  angle_deg: {type: Gain, params: {k: $angle_unit_deg}}
  roll_arg: {type: Sum, params: {signs: "++"}}
  half_turn: {type: Constant, params: {value: 180}}
  roll_mod: {type: MathFunction, params: {function: mod}}
  quarter_turn: {type: Constant, params: {value: 90}}
  roll: {type: Sum, params: {signs: "+-"}}
  pose: {type: Concatenate, params: {count: 4}}
links:
  - centroids -> uv.u
  - uv.y1 -> x_right.u1, height.x_left, u_mid.u1
  - disparity -> x_right.u2, scale.u2, half_disparity.u
  - x_right.y -> height.x_right
  - table_disparity.y -> scale.u1
  - half_disparity.y -> u_mid.u2
  - u_mid.y -> du.u1
  - centre_u.y -> du.u2, u_table.u2
  - du.y -> du_table.u1
  - scale.y -> du_table.u2, dv_table.u2
  - du_table.y -> u_table.u1
  - uv.y2 -> dv.u1
  - centre_v.y -> dv.u2, v_table.u2
  - dv.y -> dv_table.u1
  - dv_table.y -> v_table.u1
  - u_table.y -> to_robot.u
  - v_table.y -> to_robot.v
  - roll_shift.y -> roll_arg.u1
  - angles -> angle_deg.u
  - angle_deg.y -> roll_arg.u2
  - roll_arg.y -> roll_mod.u
  - half_turn.y -> roll_mod.v
  - quarter_turn.y -> roll.u1
  - roll_mod.y -> roll.u2
  - to_robot.x -> pose.u1
  - to_robot.y -> pose.u2
  - height.z -> pose.u3
  - roll.y -> pose.u4
  - pose.y -> poses
  - height.limited -> limited
  - to_robot.segment -> segment
