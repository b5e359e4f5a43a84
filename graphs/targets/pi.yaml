servolink_target: 1
description: >
  graphs/red_object_localization.yaml on a Raspberry Pi with two USB webcams 5.09 cm
  apart: the synthetic rig becomes a StereoCamera; the report, which compares with the
  rig's ground truth, goes (a camera has none); the overlay video and snapshot stay.
  Put your cameras' stable names below (ls /dev/v4l/by-id/), or give them on the command
  line: --set rig.left_device=... --set rig.right_device=...
  Run: servolink run graphs/red_object_localization.yaml --target graphs/targets/pi.yaml
       --mode realtime
remove: [report]
bind:
  rig:
    type: StereoCamera
    params:
      left_device: /dev/v4l/by-id/usb-046d_0825_LEFT-video-index0
      right_device: /dev/v4l/by-id/usb-046d_0825_RIGHT-video-index0
      resolution: $resolution        # the graph's workspace: what the localization assumes
      fps: 10
