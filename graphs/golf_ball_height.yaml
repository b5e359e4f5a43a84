servolink: 1
name: golf_ball_height
description: >
  The visual-servoing review's golf-ball measurement (seed paper 003, Sec. F;
  docs/visual-servoing.md): a camera looks straight down at a table z_ref = 1 m below its
  lens; a golf ball's distance from the lens follows from its apparent radius by the
  ratio z = R_ref / R * z_ref, R_ref the ball's radius in pixels as it lies on the table
  under the lens. Four white golf balls (21.35 mm radius) are in view, one on the table
  and three held 0.1, 0.2 and 0.3 m above it (their centres); the print shows, in the
  blobs' left-to-right order, the radius R (px, the blob's equivalent radius) and the
  distance z (m) the ratio gives.
rate: 0.1
stop_time: 0                      # one frame
parameters:
  z_ref: 1.0                      # m, lens to table
  # px: the ball on the table, under the lens (640 x 480, 60 deg: f = 554.26 px): its
  # blob's equivalent radius f r / sqrt(d^2 - r^2) at d = z_ref - r; a first run with the
  # ball there prints it
  R_ref: 12.098
  looking_down: [[1, 0, 0, 0], [0, -1, 0, 0], [0, 0, -1, 1.0], [0, 0, 0, 1]]
blocks:
  lens: {type: Constant, params: {value: $looking_down}}   # wMc: the lens 1 m above the table
  camera:
    type: BallCamera
    params:
      resolution: [640, 480]
      hfov_deg: 60
      background_color: [40, 70, 40]
      balls:
        - {color: white, radius_m: 0.02135, position_m: [-0.15, 0.0, 0.02135]}
        - {color: white, radius_m: 0.02135, position_m: [-0.05, 0.02, 0.12135]}
        - {color: white, radius_m: 0.02135, position_m: [0.05, -0.02, 0.22135]}
        - {color: white, radius_m: 0.02135, position_m: [0.15, 0.0, 0.32135]}
  grey: {type: ColorConvert, params: {conversion: BGR2GRAY}}
  threshold: {type: Threshold, params: {method: otsu, objects: bright}}
  blobs: {type: BlobAnalysis, params: {min_area: 20, order: column_major}}
  root: {type: MathFunction, params: {function: sqrt}}
  radius: {type: Gain, params: {k: 0.5}}             # equivalent radius: sqrt(4 A / pi) / 2
  reference: {type: Constant, params: {value: "$R_ref * $z_ref"}}
  distance: {type: Product, params: {ops: "*/"}}     # z = R_ref z_ref / R
  both: {type: Concatenate, params: {count: 2}}
  show: {type: Print, params: {label: "[R px, z m] per ball", format: ".3f"}}
links:
  - lens.y -> camera.wMc
  - camera.image -> grey.image
  - grey.image -> threshold.image
  - threshold.mask -> blobs.mask
  - blobs.diameters_sq -> root.u
  - root.y -> radius.u
  - reference.y -> distance.u1
  - radius.y -> distance.u2
  - radius.y -> both.u1
  - distance.y -> both.u2
  - both.y -> show.u
