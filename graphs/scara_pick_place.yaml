servolink: 1
name: scara_pick_place
description: >
  Pick and place with a SCARA from a lateral stereo pair (seed paper 004; docs/scara.md).
  Two downward web cameras side by side, 288 x 352, see boxes on a table; per camera the
  image goes to grey, the common work space is kept, a threshold makes it binary and
  the objects are tagged left to right and top to bottom, each with the centre of its
  extent and its orientation. The left and right objects are matched along the rows;
  the lateral model gives each one's height (Eq. 9), the work-space maps its X and Y
  (Eq. 1 and 2, per segment) and Eq. 10 its roll. A state chart picks the first object
  in tag order, places it on the tray at the next place, parks the arm out of the view,
  looks again, and so on until the table is empty; then the run stops and the report
  prints true against estimated pose per object and whether each was picked and placed.
  Simulated: a table with four boxes, the two cameras rendered from it and a SCARA
  (IBM 7547-like: 400 + 250 mm links, the vertical axis, the wrist roll, a gripper). On
  the real cell: --target targets/scara_cell.yaml.
rate: 0.1
stop_time: 300                    # s, a bound: the sequence stops the run when it is done
threads: 2                        # the two cameras' branches run concurrently
parameters:
  # the lateral model (Eq. 7) and the work-space maps: servolink fit writes these
  # (docs/fit.md; benchmarks/scara_calibrate.py measures the points in simulation)
  dx_px: 103
  t0: -1946.5728155339746
  f: 3640.9061488673033
  x_segment0: [-2.610529981721865, 857.9855415867155]
  x_segment1: [-2.5906323717739035, 852.957051013738]
  y_segment0: [2.6131159145569534, -375.0271283249471]
  y_segment1: [2.612171118004515, -374.9453027693795]
  # the rig: the common work space in each image (the right camera sees an object
  # 90-103 px to the left of where the left one does), the segments split at u = 230
  left_workspace: [[105, 2], [349, 2], [349, 285], [105, 285]]
  right_workspace: [[2, 2], [246, 2], [246, 285], [2, 285]]
  segments: [[0, 230, 0, 287], [230, 351, 0, 287]]
  # the task
  safe_z: -60                     # mm, the height the arm moves at
  grip_depth: 20                  # mm, the jaws' tips below an object's top face: the
                                  # gripper holds 5-30 mm of a side, so Z may be 1 px off
  place_x0: 100                   # mm: the tray, outside the cameras' view: four
  place_dx: 80                    # places a row, two rows
  place_y0: 420
  place_dy: 80
  park_x: 0
  park_y: 430
  max_picks: 8                    # attempts in all, then stop
blocks:
  world:
    type: TableWorld
    params:
      objects:
        - {center_mm: [470, -160], size_mm: [70, 35], height_mm: 40, yaw_deg: 20}
        - {center_mm: [300, 130], size_mm: [60, 40], height_mm: 60, yaw_deg: -35}
        - {center_mm: [520, 170], size_mm: [80, 30], height_mm: 90, yaw_deg: 70}
        - {center_mm: [250, -110], size_mm: [55, 30], height_mm: 45, yaw_deg: -80}
  rig:                            # on the cell: StereoCamera (targets/scara_cell.yaml)
    type: TableStereo
    params: {table_color: [60, 60, 60], object_color: [215, 215, 215]}
  detect_left:
    subsystem: subsystems/table_detection.yaml
    params: {workspace: $left_workspace}
  detect_right:
    subsystem: subsystems/table_detection.yaml
    params: {workspace: $right_workspace}
  match:                          # left-right pairs along the rows: d = x_left - x_right
    type: DisparityLocalization
    params: {baseline_m: 0.2346, hfov_deg: 50, resolution: [352, 288], epipolar_tol_px: 3,
             area_ratio_max: 2.0, max_disparity_px: 150}
  poses:
    subsystem: subsystems/table_poses.yaml
    params: {dx_px: $dx_px, t0: $t0, f: $f, boxes: $segments,
             x_coefficients: [$x_segment0, $x_segment1],
             y_coefficients: [$y_segment0, $y_segment1]}
  first: {type: Selector, params: {indices: [0], on_missing: nan}}
  first_pose: {type: Demux, params: {count: 4}}
  sequence:
    type: StateChart
    params:
      input_data: [n, x0, y0, z0, r0, done, fault]
      output_data: {tx: $park_x, ty: $park_y, tz: 0.0, tr: 0.0, grip: 0.0, seq: 0.0,
                    latch: 0.0, finished: 0.0, failed: 0.0}
      local_data: {picks: 0.0, waited: 0.0, cx: 0.0, cy: 0.0, cz: 0.0, cr: 0.0,
                   safe_z: $safe_z, grip_depth: $grip_depth, z_min: -220.0,
                   place_x0: $place_x0, place_dx: $place_dx, place_y0: $place_y0,
                   place_dy: $place_dy,
                   park_x: $park_x, park_y: $park_y, max_picks: $max_picks}
      default: START
      chart:
        START: {}
        LOOK:
          entry: latch = 1; waited = 0
          during: latch = 0; waited = waited + 1
        ABOVE_PICK:
          entry: tx = cx; ty = cy; tz = safe_z; tr = cr; grip = 0; seq = seq + 1
        DOWN_PICK:
          entry: tz = max(cz - grip_depth, z_min); seq = seq + 1
        GRIP:
          entry: grip = 1; seq = seq + 1
        UP_PICK:
          entry: tz = safe_z; seq = seq + 1
        ABOVE_PLACE:
          entry: >-
            tx = place_x0 + mod(picks, 4) * place_dx;
            ty = place_y0 + floor(picks / 4) * place_dy; seq = seq + 1
        DOWN_PLACE:
          entry: tz = max(cz - grip_depth, z_min); seq = seq + 1
        RELEASE:
          entry: grip = 0; seq = seq + 1
        UP_PLACE:
          entry: tz = safe_z; seq = seq + 1
        PARK:
          entry: tx = park_x; ty = park_y; tz = 0; seq = seq + 1; picks = picks + 1
        FINISHED:
          entry: finished = 1
        FAULTED:
          entry: failed = 1; finished = 1
      transitions:
        - {from: START, to: LOOK}
        - {from: LOOK, to: FINISHED, guard: n == 0 or picks >= max_picks}
        - {from: LOOK, to: ABOVE_PICK, guard: x0 == x0 and z0 == z0 and r0 == r0,
           action: cx = x0; cy = y0; cz = z0; cr = r0}
        - {from: LOOK, to: FAULTED, guard: waited >= 10}   # objects seen, none measurable
        - {from: ABOVE_PICK, to: FAULTED, guard: fault != 0}
        - {from: ABOVE_PICK, to: DOWN_PICK, guard: done == seq}
        - {from: DOWN_PICK, to: FAULTED, guard: fault != 0}
        - {from: DOWN_PICK, to: GRIP, guard: done == seq}
        - {from: GRIP, to: FAULTED, guard: fault != 0}
        - {from: GRIP, to: UP_PICK, guard: done == seq}
        - {from: UP_PICK, to: FAULTED, guard: fault != 0}
        - {from: UP_PICK, to: ABOVE_PLACE, guard: done == seq}
        - {from: ABOVE_PLACE, to: FAULTED, guard: fault != 0}
        - {from: ABOVE_PLACE, to: DOWN_PLACE, guard: done == seq}
        - {from: DOWN_PLACE, to: FAULTED, guard: fault != 0}
        - {from: DOWN_PLACE, to: RELEASE, guard: done == seq}
        - {from: RELEASE, to: FAULTED, guard: fault != 0}
        - {from: RELEASE, to: UP_PLACE, guard: done == seq}
        - {from: UP_PLACE, to: FAULTED, guard: fault != 0}
        - {from: UP_PLACE, to: PARK, guard: done == seq}
        - {from: PARK, to: FAULTED, guard: fault != 0}
        - {from: PARK, to: LOOK, guard: done == seq}
  target: {type: Mux, params: {count: 4}}
  robot:
    type: ScaraPlant              # on the cell: ScaraSerial (targets/scara_cell.yaml)
    params: {initial_pose: [$park_x, $park_y, 0, 0]}
  finish: {type: Stop}
  report:
    type: PickReport
    params:
      places_mm:                  # the chart's places, in the order of the picks
        - ["$place_x0", "$place_y0"]
        - ["$place_x0 + $place_dx", "$place_y0"]
        - ["$place_x0 + 2 * $place_dx", "$place_y0"]
        - ["$place_x0 + 3 * $place_dx", "$place_y0"]
        - ["$place_x0", "$place_y0 + $place_dy"]
        - ["$place_x0 + $place_dx", "$place_y0 + $place_dy"]
        - ["$place_x0 + 2 * $place_dx", "$place_y0 + $place_dy"]
        - ["$place_x0 + 3 * $place_dx", "$place_y0 + $place_dy"]
      csv: out/scara_pick_place.csv
links:
  - world.objects -> rig.objects, report.objects
  - world.states -> report.states
  - rig.left -> detect_left.image
  - rig.right -> detect_right.image
  - detect_left.centroids -> match.left_centroids, poses.centroids
  - detect_right.centroids -> match.right_centroids
  - detect_left.areas -> match.left_areas
  - detect_right.areas -> match.right_areas
  - match.disparity -> poses.disparity
  - detect_left.orientations -> poses.angles
  - poses.poses -> first.u, report.poses
  - first.y -> first_pose.u
  - detect_left.count -> sequence.n
  - first_pose.y1 -> sequence.x0
  - first_pose.y2 -> sequence.y0
  - first_pose.y3 -> sequence.z0
  - first_pose.y4 -> sequence.r0
  - robot.done -> sequence.done
  - robot.fault -> sequence.fault
  - sequence.tx -> target.u1
  - sequence.ty -> target.u2
  - sequence.tz -> target.u3
  - sequence.tr -> target.u4
  - target.y -> robot.target
  - sequence.grip -> robot.grip
  - sequence.seq -> robot.seq
  - robot.pose -> world.pose
  - robot.gripper -> world.gripper
  - sequence.latch -> report.latch
  - sequence.finished -> finish.u
