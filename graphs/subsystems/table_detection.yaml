servolink: 1
name: table_detection
description: >
  One camera of the SCARA paper's lateral stereo pair (seed 004, Sec. 3;
  docs/scara.md): RGB to grey, a threshold to binary (dark objects, at a level chosen
  for the lights, or Otsu's), the pixels outside the two cameras' common work space
  cleared, small blobs dropped as noise (min_area), the objects tagged left to right
  and top to bottom (column-major, MATLAB's bwlabel order), each centroid the centre of
  its pixel extent, and the orientation of each (moments, and the paper's nearest
  contour point).
inputs: [image]
outputs: [centroids, areas, count, orientations, contour_angles, bboxes, mask]
parameters:
  workspace: [[0, 0], [351, 0], [351, 287], [0, 287]]   # [u, v] px, the common work space
  method: fixed                   # or otsu or adaptive
  level: 170                      # lit top faces (about 215) above their sides and the table
  objects: bright
  min_area: 40                    # px^2: noise, not objects
blocks:
  grey: {type: ColorConvert, params: {conversion: BGR2GRAY}}
  threshold: {type: Threshold, params: {method: $method, level: $level, objects: $objects}}
  workspace: {type: WorkspaceMask, params: {polygon: $workspace, fill: [0]}}
  blobs:
    type: BlobAnalysis
    params: {min_area: $min_area, max_blobs: 20, order: column_major, centroids: extent,
             contour_angles: true}
links:
  - image -> grey.image
  - grey.image -> threshold.image
  - threshold.mask -> workspace.image
  - workspace.image -> blobs.mask, mask
  - blobs.centroids -> centroids
  - blobs.areas -> areas
  - blobs.count -> count
  - blobs.orientations -> orientations
  - blobs.contour_angles -> contour_angles
  - blobs.bboxes -> bboxes
