servolink: 1
name: stepper_eye
description: >
  One camera of the stepper ranging rig (docs/stepper-ranging.md): it finds the stored
  reference object by its colour and shape (ObjectMatcher), turns its stepper to search and centre it (the
  paper's search as a state chart) and says where its line of sight points. The angle of
  the object off the image centre is the paper's P1 / P = D1 / D (pixel offset over
  image width = angle offset over field of view), positive to the left. SEARCH (leaf 1)
  turns anticlockwise by search_steps (18 degrees) every frame until the object is found
  in the right half of the image; TRACK (leaf 2) turns by the whole steps nearest the
  offset (at most max_steps a frame), so the object sits within half a step of the
  centre (centred), and goes back to SEARCH after lost_frames frames without it. The
  steps sent are counted (count: the steps before this frame, so the position this
  frame was taken from); pan_deg = -count * step_deg wrapped to [-180, 180) is the line
  of sight from the steps alone, azimuth_deg = pan_deg + offset from steps and pixels
  (anticlockwise positive, 0 straight ahead).
inputs: [image, reference, outline]
outputs: [steps, found, centred, pan_deg, azimuth_deg, score]
parameters:
  step_deg: 0.9            # one motor step
  search_steps: 20         # 18 degrees
  max_steps: 20            # the largest move in one frame (the plant's max_steps_per_tick)
  lost_frames: 3
  width_px: 320
  hfov_deg: 60
  threshold: 0.6
blocks:
  match: {type: ObjectMatcher, params: {threshold: $threshold}}
  offset:                  # P1 / P = D1 / D: (cx - u) / W * hfov, cx = (W - 1) / 2
    type: Fcn
    params: {input_names: [u], constants: {W: $width_px, hfov: $hfov_deg},
             expression: "((W - 1) / 2 - u) / W * hfov"}
  mode:
    type: StateChart
    params:
      input_data: [found, offset_deg]
      output_data: {steps: 0.0, centred: 0.0}
      local_data: {missing: 0.0, step_deg: $step_deg, search_steps: $search_steps,
                   max_steps: $max_steps, lost_frames: $lost_frames}
      default: SEARCH
      chart:
        SEARCH:
          entry: centred = 0
          during: steps = -search_steps
        TRACK:
          entry: missing = 0
          during: >-
            missing = 0 if found else missing + 1;
            steps = max(-max_steps, min(max_steps, -round(offset_deg / step_deg))) if found else 0;
            centred = found and abs(offset_deg) <= step_deg / 2
      transitions:
        - from: SEARCH
          to: TRACK
          guard: found and offset_deg < 0
          action: steps = max(-max_steps, min(max_steps, -round(offset_deg / step_deg)))
        - {from: TRACK, to: SEARCH, guard: missing >= lost_frames, action: steps = -search_steps}
  sent: {type: Sum, params: {signs: "++"}}
  count: {type: UnitDelay, params: {initial: 0.0}}
  pan:
    type: Fcn
    params: {input_names: [count], constants: {step: $step_deg},
             expression: "mod(-count * step + 180, 360) - 180"}
  azimuth: {type: Sum, params: {signs: "++"}}
links:
  - image -> match.image
  - reference -> match.reference
  - outline -> match.outline
  - match.found -> mode.found, found
  - match.u -> offset.u
  - match.score -> score
  - offset.y -> mode.offset_deg, azimuth.u2
  - mode.steps -> steps, sent.u1
  - mode.centred -> centred
  - count.y -> sent.u2, pan.count
  - sent.y -> count.u
  - pan.y -> pan_deg, azimuth.u1
  - azimuth.y -> azimuth_deg
