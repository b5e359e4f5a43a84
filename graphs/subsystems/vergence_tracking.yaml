servolink: 1
name: vergence_tracking
description: >
  The vergence paper's search / cue / track / lost logic (Seed 000, Sec. I and III, Fig. 3)
  with a PID per camera (Eq. 7). Servo angles in degrees, 90 straight ahead, larger
  turning the camera left (counter-clockwise seen from above) for both servos, so the
  Eq. 7 rule angle_new = angle_old - (p + i + d) turns each camera toward an object right
  of its image centre (error > 0). SEARCH sweeps both cameras together; the first camera
  to see the object keeps it centred and cues the other (CUE_L / CUE_R), which turns
  from where it is toward convergence, one cue_step a frame, until it sees the object
  too; TRACK centres it in both; `locked` once both errors stay within lock_px for
  lock_frames frames. Losing the object in both images holds the angles for lost_frames
  frames (LOST), then searches again. Each PID is held at zero while its camera does
  not see the object (reset), so nothing winds up while it searches. use_pid: 0 replaces
  the PID by the paper's rule without PID (Fig. 7): one fixed_step_deg a frame toward
  the object while its error exceeds lock_px.
inputs: [err_l, seen_l, err_r, seen_r]
outputs: [cmd_l, cmd_r, locked, mode]
parameters:
  Kp: 0.05                  # deg per px (Kp times 4.8 px/deg: 0.24 of the error a frame)
  Ki: 0.0                   # deg per px and second (an I term winds the loop up: Eq. 7 already integrates)
  Kd: 0.0                   # deg s per px
  sweep_min_deg: 50.0
  sweep_max_deg: 130.0
  sweep_step_deg: 1.5       # per frame
  cue_step_deg: 1.0         # per frame
  max_vergence_deg: 90.0
  travel_min_deg: 10.0
  travel_max_deg: 170.0
  lock_px: 3.0
  lock_frames: 10           # = the ranging's angle window: its mean holds only locked angles
  lost_frames: 10
  use_pid: 1                # 0: the fixed-step rule instead of the PID
  fixed_step_deg: 0.5       # the fixed-step rule's step a frame
blocks:
  unseen_l: {type: Logical, params: {operator: NOT}}
  unseen_r: {type: Logical, params: {operator: NOT}}
  pid_l: {type: DiscretePID, params: {P: $Kp, I: $Ki, D: $Kd, N: 10.0, reset_on: level}}
  pid_r: {type: DiscretePID, params: {P: $Kp, I: $Ki, D: $Kd, N: 10.0, reset_on: level}}
  logic:
    type: StateChart
    params:
      input_data: [seen_l, seen_r, err_l, err_r, corr_l, corr_r]
      output_data: {cmd_l: 90.0, cmd_r: 90.0, locked: 0.0}
      local_data: {sweep_dir: 1.0, vergence: 0.0, lost_n: 0.0, still_n: 0.0,
                   lo: $travel_min_deg, hi: $travel_max_deg,
                   sweep_min: $sweep_min_deg, sweep_max: $sweep_max_deg,
                   sweep_step: $sweep_step_deg, cue_step: $cue_step_deg,
                   max_vergence: $max_vergence_deg, lock_px: $lock_px,
                   lock_frames: $lock_frames, lost_frames: $lost_frames,
                   use_pid: $use_pid, fixed_step: $fixed_step_deg, step_l: 0.0,
                   step_r: 0.0}
      default: SEARCH
      chart:
        SEARCH:
          entry: locked = 0; cmd_r = cmd_l
          during: >-
            cmd_l = min(max(cmd_l + sweep_dir * sweep_step, sweep_min), sweep_max);
            sweep_dir = -1 if cmd_l >= sweep_max else (1 if cmd_l <= sweep_min else sweep_dir);
            cmd_r = cmd_l
        CUE_L:
          entry: locked = 0; vergence = max(cmd_r - cmd_l, 0)
          during: >-
            step_l = corr_l if use_pid else fixed_step * sign(err_l) * (abs(err_l) > lock_px);
            cmd_l = min(max(cmd_l - step_l, lo), hi);
            vergence = vergence + cue_step if vergence < max_vergence else 0;
            cmd_r = min(cmd_l + vergence, hi)
        CUE_R:
          entry: locked = 0; vergence = max(cmd_r - cmd_l, 0)
          during: >-
            step_r = corr_r if use_pid else fixed_step * sign(err_r) * (abs(err_r) > lock_px);
            cmd_r = min(max(cmd_r - step_r, lo), hi);
            vergence = vergence + cue_step if vergence < max_vergence else 0;
            cmd_l = max(cmd_r - vergence, lo)
        TRACK:
          entry: still_n = 0
          during: >-
            step_l = corr_l if use_pid else fixed_step * sign(err_l) * (abs(err_l) > lock_px);
            cmd_l = min(max(cmd_l - step_l, lo), hi);
            step_r = corr_r if use_pid else fixed_step * sign(err_r) * (abs(err_r) > lock_px);
            cmd_r = min(max(cmd_r - step_r, lo), hi);
            still_n = still_n + 1 if abs(err_l) <= lock_px and abs(err_r) <= lock_px else 0;
            locked = still_n >= lock_frames
          exit: locked = 0
        LOST:
          entry: lost_n = 0; locked = 0
          during: lost_n = lost_n + 1
      transitions:
        - {from: SEARCH, to: TRACK, guard: seen_l and seen_r}
        - {from: SEARCH, to: CUE_L, guard: seen_l}
        - {from: SEARCH, to: CUE_R, guard: seen_r}
        - {from: CUE_L, to: TRACK, guard: seen_l and seen_r}
        - {from: CUE_L, to: CUE_R, guard: not seen_l and seen_r}
        - {from: CUE_L, to: LOST, guard: not seen_l}
        - {from: CUE_R, to: TRACK, guard: seen_l and seen_r}
        - {from: CUE_R, to: CUE_L, guard: seen_l and not seen_r}
        - {from: CUE_R, to: LOST, guard: not seen_r}
        - {from: TRACK, to: LOST, guard: not seen_l and not seen_r}
        - {from: TRACK, to: CUE_L, guard: not seen_r}
        - {from: TRACK, to: CUE_R, guard: not seen_l}
        - {from: LOST, to: TRACK, guard: seen_l and seen_r}
        - {from: LOST, to: CUE_L, guard: seen_l}
        - {from: LOST, to: CUE_R, guard: seen_r}
        - {from: LOST, to: SEARCH, guard: lost_n >= lost_frames}
links:
  - err_l -> pid_l.e, logic.err_l
  - err_r -> pid_r.e, logic.err_r
  - seen_l -> unseen_l.u1, logic.seen_l
  - seen_r -> unseen_r.u1, logic.seen_r
  - unseen_l.y -> pid_l.reset
  - unseen_r.y -> pid_r.reset
  - pid_l.u -> logic.corr_l
  - pid_r.u -> logic.corr_r
  - logic.cmd_l -> cmd_l
  - logic.cmd_r -> cmd_r
  - logic.locked -> locked
  - logic.state -> mode
