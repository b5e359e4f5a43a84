servolink_target: 1
description: >
  graphs/scara_pick_place.yaml on the paper's cell (seed 004; docs/scara.md): two USB
  web cameras side by side above the table, 288 x 352, and the SCARA's controller on a
  serial line (ScaraSerial: the move and gripper lines, each acknowledged; set the
  templates, units and limits to your controller's). The simulated table (world), its
  rendering and the report against the ground truth go; the rendered rig becomes a
  StereoCamera and the simulated arm the serial robot, on the same links: the chart
  sends each move and waits for its acknowledgement. A print shows the poses the graph
  measures, once a second. Fit the work-space maps and the lateral model on the cell
  first (docs/fit.md). Give the devices on the command line:
  --set rig.left_device=/dev/v4l/by-id/... --set rig.right_device=...
  --set robot.port=/dev/serial/by-id/...
  Run: servolink run graphs/scara_pick_place.yaml --target graphs/targets/scara_cell.yaml
       --mode realtime
remove: [world, report]
bind:
  rig:
    type: StereoCamera
    params:
      left_device: /dev/v4l/by-id/usb-LEFT-video-index0
      right_device: /dev/v4l/by-id/usb-RIGHT-video-index0
      resolution: [352, 288]      # what the maps and the lateral model were fitted at
      fps: 10
  robot:
    type: ScaraSerial
    params:
      port: /dev/ttyUSB0
      baud: 9600
      move: "MOVE {x} {y} {z} {r}"
      grip_close: GRIP CLOSE
      grip_open: GRIP OPEN
      ack: OK
      error_prefix: ERR
      decimals: 1
      ack_timeout_s: 30
      initial_pose: [$park_x, $park_y, 0, 0]
      safe_command: HOME
add:
  cell_slow: {type: RateTransition, rate: 1.0}
  cell_show: {type: Print, params: {label: "objects [X, Y, Z_top mm, roll deg]", format: ".1f"}}
links:
  - poses.poses -> cell_slow.in
  - cell_slow.out -> cell_show.u
