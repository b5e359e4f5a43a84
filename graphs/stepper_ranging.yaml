servolink: 1
name: stepper_ranging
description: >
  Distance by stepper-mounted cameras (docs/stepper-ranging.md): two cameras BC = 20 cm
  apart, each on a stepper of 0.9 degrees a step. The object is stored first (the
  paper's database: its colour histogram and outline from the left camera's first
  frame, inside roi), then each camera finds it by colour and shape (ObjectMatcher),
  searches anticlockwise in 18 degree
  steps until it falls in the right half of the image and centres it
  (subsystems/stepper_eye.yaml). The inner angles of triangle ABC at the cameras,
  D1 = 90 + the left line of sight's azimuth and D2 = 90 - the right's, give the
  distance AE (TriangleRanging), from steps and pixels and from the steps alone; it
  counts (valid) once both cameras are centred. The buzzer sounds while both cameras
  find the object. Simulated: the synthetic rig panned by a stepper plant, a red ball
  that moves, jumps out of view (to the left), and back (to the right: the search goes
  round); the print shows, twice a second, [distance from steps and pixels, from steps
  alone, true distance] in metres (NaN until both are centred) and the buzzer.
  On the paper's serial board: --target targets/stepper_board.yaml.
rate: 0.1
threads: 2
parameters:
  baseline_m: 0.2
  step_deg: 0.9
  search_deg: 18           # the search's turn a frame
  max_steps: 20            # the largest move in one frame, commanded and made
  hfov_deg: 60
  width_px: 320
  height_px: 240
  radius_m: 0.03
  min_distance_m: 0.2
blocks:
  rig:
    type: SyntheticStereo
    params:
      resolution: [$width_px, $height_px]
      baseline_m: $baseline_m
      hfov_deg: $hfov_deg
      background: clutter
      noise_std: 2
      objects:
        # [t, x, y, z] in the rig frame (x forward, y left, z up), m: in front of the
        # left camera for the preview, away to 1 m, out of view to the left at 2.5 s,
        # back at 4.5 s at the right, then away to 1.5 m
        - color: red
          radius_m: $radius_m
          trajectory:
            waypoints: [[0.0, 0.5, 0.1, 0.0], [0.5, 0.5, 0.1, 0.0], [2.0, 1.0, 0.0, 0.0],
                        [2.5, 1.0, 0.0, 0.0], [2.55, 0.8, 0.9, 0.0], [4.5, 0.8, 0.9, 0.0],
                        [4.55, 0.7, -0.05, 0.0], [7.0, 0.7, -0.05, 0.0],
                        [9.0, 1.5, 0.1, 0.0]]
  capture: {type: Constant, params: {value: 1}}   # store the first frame's object
  reference:
    type: ReferenceStore
    params: {roi: ["$width_px / 2 - 10", "$height_px / 2 - 10", 20, 20]}
  eye_left:
    subsystem: subsystems/stepper_eye.yaml
    params: &eye {step_deg: $step_deg, search_steps: "round($search_deg / $step_deg)",
                  max_steps: $max_steps, width_px: $width_px, hfov_deg: $hfov_deg}
  eye_right:
    subsystem: subsystems/stepper_eye.yaml
    params: *eye
  to_motors: {type: Mux, params: {count: 2}}     # [right, left]: the board's a/b, c/d
  motors: {type: StepperPlant, params: {motors: 2, step_deg: $step_deg, max_steps_per_tick: $max_steps}}
  pans: {type: Demux, params: {count: 2}}
  # inner angles of triangle ABC at B (left camera) and C (right camera)
  d1: {type: Fcn, params: {input_names: [a], expression: "90 + a"}}
  d2: {type: Fcn, params: {input_names: [a], expression: "90 - a"}}
  d1_steps: {type: Fcn, params: {input_names: [a], expression: "90 + a"}}
  d2_steps: {type: Fcn, params: {input_names: [a], expression: "90 - a"}}
  range:
    type: TriangleRanging
    params: {baseline_m: $baseline_m, min_distance_m: $min_distance_m}
  range_steps:
    type: TriangleRanging
    params: {baseline_m: $baseline_m, min_distance_m: $min_distance_m}
  locked: {type: Logical, params: {operator: AND, count: 2}}
  buzzer: {type: Logical, params: {operator: AND, count: 2}}
  distance:
    type: Fcn
    params: {input_names: [d, ok], expression: "d if ok else nan"}
  distance_steps:
    type: Fcn
    params: {input_names: [d, ok], expression: "d if ok else nan"}
  # the true distance from E, the middle of BC (the rig's origin), in the plane of the
  # cameras
  object: {type: Selector, params: {indices: [0]}}
  xyz: {type: Demux, params: {count: 3}}
  true_distance: {type: Fcn, params: {input_names: [x, y], expression: "hypot(x, y)"}}
  readings: {type: Mux, params: {count: 4}}
  slow: {type: RateTransition, rate: 0.5}
  show: {type: Print, params: {label: "distance m [steps+pixels, steps, true], buzzer", format: ".3f"}}
links:
  - rig.left -> reference.image, eye_left.image
  - rig.right -> eye_right.image
  - capture.y -> reference.capture
  - reference.histogram -> eye_left.reference, eye_right.reference
  - reference.outline -> eye_left.outline, eye_right.outline
  - eye_right.steps -> to_motors.u1
  - eye_left.steps -> to_motors.u2
  - to_motors.y -> motors.steps
  - motors.pan -> pans.u
  - pans.y1 -> rig.pan_right
  - pans.y2 -> rig.pan_left
  - eye_left.azimuth_deg -> d1.a
  - eye_right.azimuth_deg -> d2.a
  - eye_left.pan_deg -> d1_steps.a
  - eye_right.pan_deg -> d2_steps.a
  - d1.y -> range.d1_deg
  - d2.y -> range.d2_deg
  - d1_steps.y -> range_steps.d1_deg
  - d2_steps.y -> range_steps.d2_deg
  - eye_left.centred -> locked.u1
  - eye_right.centred -> locked.u2
  - eye_left.found -> buzzer.u1
  - eye_right.found -> buzzer.u2
  - range.distance -> distance.d
  - locked.y -> distance.ok, distance_steps.ok
  - range_steps.distance -> distance_steps.d
  - rig.truth -> object.u
  - object.y -> xyz.u
  - xyz.y1 -> true_distance.x
  - xyz.y2 -> true_distance.y
  - distance.y -> readings.u1
  - distance_steps.y -> readings.u2
  - true_distance.y -> readings.u3
  - buzzer.y -> readings.u4
  - readings.y -> slow.in
  - slow.out -> show.u
