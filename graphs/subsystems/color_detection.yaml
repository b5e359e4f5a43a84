servolink: 1
name: color_detection
description: >
  The thesis's Color Detection system (Fig. 3.6): BGR -> HSV, threshold red (two hue
  bands, Table 3.2), closing then opening, blob analysis. The centroids weigh each blob's
  edge pixels by their coverage, unmixed from the colour image between the blob's colour
  and the background beside it (BlobAnalysis's image input), which keeps them within a
  few thousandths of a pixel on small, far objects over any background.
inputs: [image]
outputs: [centroids, areas, count, bboxes, diameters_sq, mask]
parameters:
  hue: [[0, 10], [170, 180]]      # red wraps around hue 0: two ranges
  sat: [100, 255]
  val: [70, 255]
  kernel: [3, 3]
  min_area: 4
blocks:
  hsv: {type: ColorConvert, params: {conversion: BGR2HSV}}
  threshold: {type: HSVThreshold, params: {hue: $hue, sat: $sat, val: $val}}
  clean: {type: Morphology, params: {ops: [close, open], kernel: $kernel, shape: rect}}
  blobs: {type: BlobAnalysis, params: {min_area: $min_area, max_blobs: 10}}
links:
  - image -> hsv.image, blobs.image
  - hsv.image -> threshold.image
  - threshold.mask -> clean.mask
  - clean.mask -> blobs.mask, mask
  - blobs.centroids -> centroids
  - blobs.areas -> areas
  - blobs.count -> count
  - blobs.bboxes -> bboxes
  - blobs.diameters_sq -> diameters_sq
