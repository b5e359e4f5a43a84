servolink: 1
name: vergence_detection
description: >
  One camera's detection of the vergence paper's green object (Seed 000, Sec. IV-V):
  the flicker filter (rows' gains equalised against fluorescent banding), background
  suppression (pixels near the frame's median colour blacked out, which follows the
  panning camera), BGR -> HSV, the green threshold, an opening, the contour size limit
  (min_area, max_area: smaller blobs are noise, larger ones too near), the first blob's
  centroid (held while none is seen), and the Eq. 7 error: object centre - image centre,
  in pixels, positive when the object is right of centre, steadied by a moving average.
inputs: [image]
outputs: [err_px, seen]
parameters:
  cx_px: 159.5              # image centre column, (W - 1) / 2
  hue: [[40, 80]]           # green, OpenCV hue scale (0-180)
  sat: [90, 255]            # the greenish background (sat 112) passes: suppression removes it
  val: [50, 255]
  tolerance_dn: 30          # background suppression
  min_area_px: 12
  max_area_px: 20000
  window: 3                 # moving average of the centroid error (frames)
blocks:
  deflicker: {type: FlickerFilter}
  suppress: {type: BackgroundSuppression, params: {tolerance: $tolerance_dn}}
  hsv: {type: ColorConvert, params: {conversion: BGR2HSV}}
  threshold: {type: HSVThreshold, params: {hue: $hue, sat: $sat, val: $val, soft_weight: true}}
  clean: {type: Morphology, params: {ops: [open], kernel: [3, 3], shape: rect}}
  blobs:
    type: BlobAnalysis
    params: {min_area: $min_area_px, max_area: $max_area_px, max_blobs: 1, order: area_desc}
  first: {type: Selector, params: {indices: [0], on_missing: hold, initial: $cx_px}}
  uv: {type: Demux, params: {count: 2}}
  error: {type: Fcn, params: {input_names: [u], constants: {cx: $cx_px}, expression: "u - cx"}}
  smooth: {type: MovingAverage, params: {window: $window}}
links:
  - image -> deflicker.image
  - deflicker.image -> suppress.image
  - suppress.image -> hsv.image
  - hsv.image -> threshold.image
  - threshold.mask -> clean.mask
  - threshold.weight -> blobs.weight
  - clean.mask -> blobs.mask
  - blobs.centroids -> first.u
  - first.y -> uv.u
  - first.valid -> seen
  - uv.y1 -> error.u
  - error.y -> smooth.u
  - smooth.y -> err_px
