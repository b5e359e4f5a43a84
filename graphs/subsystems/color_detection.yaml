servolink: 1
name: color_detection
description: >
  The thesis's Color Detection system (Fig. 3.6): BGR -> HSV, threshold red (two hue
  bands, Table 3.2), closing then opening, blob analysis. Sub-pixel centroids weigh each
  blob's edge pixels: `centroids: weighted` (the default) by their chroma in the red band
  (HSVThreshold's soft weight), `unmixed` by their coverage unmixed from the colour image
  between the blob's colour and the background beside it, 2-5 x more accurate over
  clutter at about five times the blob analysis's cost (docs/vision-conventions.md,
  "Sub-pixel centroids"); `binary` by none.
inputs: [image]
outputs: [centroids, areas, count, bboxes, diameters_sq, mask]
parameters:
  hue: [[0, 10], [170, 180]]      # red wraps around hue 0: two ranges
  sat: [100, 255]
  val: [70, 255]
  kernel: [3, 3]
  min_area: 4
  centroids: weighted             # or unmixed (more accurate, slower) or binary
blocks:
  hsv: {type: ColorConvert, params: {conversion: BGR2HSV}}
  threshold: {type: HSVThreshold, params: {hue: $hue, sat: $sat, val: $val, soft_weight: true}}
  clean: {type: Morphology, params: {ops: [close, open], kernel: $kernel, shape: rect}}
  blobs: {type: BlobAnalysis, params: {min_area: $min_area, max_blobs: 10, centroids: $centroids}}
links:
  - image -> hsv.image, blobs.image
  - hsv.image -> threshold.image
  - threshold.mask -> clean.mask
  - threshold.weight -> blobs.weight
  - clean.mask -> blobs.mask, mask
  - blobs.centroids -> centroids
  - blobs.areas -> areas
  - blobs.count -> count
  - blobs.bboxes -> bboxes
  - blobs.diameters_sq -> diameters_sq
