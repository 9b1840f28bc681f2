# Pipeline parameters of `doorkit recognize` and `doorkit library build`.
# Metres, RGB units (0-255) and pixels; unknown keys are rejected.
# The defaults have one source, the config classes (toolkit/perception/config.py,
# toolkit/recognition/config.py); this file restates them for reading and editing, and
# tests/test_config_loader.py checks each key against them. It ships in the package (an
# installed doorkit reads it); configs/pipeline/default.yaml is a link to it.
noise:                 # the depth noise sigma(z) = c0 + c1 z + c2 z^2 (m) that widens the door and handle tests
  source: auto                 # auto: the scan's sensor record, else coefficients, else estimated from the scan | record | config | estimate
  coefficients: null           # [c0, c1, c2] (m), e.g. a named sensor's (doorkit recognize --sensor NAME)
  name: null
  lag_px: 12                   # estimate: pixels between the three depths of a second difference (past a stereo matcher's correlation)
  step_px: 4                   # estimate: every step_px-th pixel is sampled
  correlation_step_px: 8       # correlation width of the noise (handle stage noise test): every 8th pixel of the image
  max_noise_ratio: 0.25        # sigma at the handle over its standoff beyond which the type is undecidable (unknown_handle): under 4 sigma it stands where noise blobs over the 2.5-sigma floor do
  min_median_sigmas: 2.6      # ... unless the median of its heights reaches this many sigma (a large noise patch stands at the floor it crossed)
  gate_alpha: 0.001            # ... and its excess over them what noise alone reaches on the scan with this probability (a small patch stands on few points)
resolution:
  reference_focal_px: 580.0    # a reference scale, not a sensor: the pixel counts below were tuned on images of this focal length; others scale them
pass_through:          # pcl::PassThrough on z (depth), metres; null: the scan's sensor record's working range
  z_min: null                  # (min_range, max_range), else every depth the scan holds
  z_max: null
range_image:           # unorganised clouds (PCD with HEIGHT 1, PLY, arrays) seen from the origin
  enabled: true                # are projected to a planar range image and take the organised stages
  pitch: null                  # rad per pixel; null: the rays' own spacing
  max_side: 2048               # pixels
door:
  stride: 4                    # pixel step of the grid used for colour region growing
  distance_threshold: 0.03     # RegionGrowingRGB setDistanceThreshold (m)
  point_color_threshold: 10.0  # setPointColorThreshold (RGB)
  region_color_threshold: 8.0  # setRegionColorThreshold (RGB)
  min_cluster_size: 50         # setMinClusterSize (points on the strided grid)
  neighbor_gate: 0.03          # adjacent pixels are linked only within this distance (m)
  plane_threshold: 0.01        # RANSAC plane distance threshold (m), the paper's value
  plane_iterations: 100
  plane_refit_k: 2.5           # the plane refit on the region's points within this many sigma of depth noise (0: off)
  plane_refit_iterations: 0    # refits of the plane (0: RANSAC's plane as PCL leaves it)
  outline: convex              # convex | concave
  concave_alpha: 0.1
  edge_row_step: 2             # rows between two edge samples (full resolution)
  edge_line_threshold: 0.008   # RANSAC threshold of the edge lines (m)
  edge_plane_threshold: 0.006  # leaf pixels: median-filtered height below this (m)
  edge_smooth_rows: 15         # leaf pixels: heights averaged over this many rows along the edges first
  edge_median_px: 5
  edge_gap_px: 3
  min_run_fraction: 0.5
  voxel_size: 0.01             # voxel grid for unorganised clouds (m)
  min_door_points: 300
  edge_noise_k: 1.5            # leaf pixels: or below this many sigma of the sensor's depth noise
  join_coplanar: true          # regions of the door's colour in its plane join it (a bar across the leaf splits it)
  colour_window: 2             # each grid cell's colour: the mean of this many pixels square (camera noise)
  hinge_offset: 0.0            # hinge axis offset outward from the visible edge (m)
handle:
  min_height: 0.01             # band above the door plane (m)
  max_height: 0.15
  sor_mean_k: 20               # StatisticalOutlierRemoval meanK
  sor_stddev: 2.0              # stddevMulThresh
  cluster_tolerance: 0.02      # Euclidean clustering (m)
  min_cluster_size: 20         # points; a lever at 2.2 m shows only ~50 pixels
  normal_step: 2               # organised normals pixel step
  normal_k: 20                 # PCA normals k (unorganised clouds)
  max_depth_change: 0.01
  edge_margin: 0.01            # candidates this close to a door edge are dropped (m)
  min_peak_height: 0.025       # the handle cluster must reach this standoff (m)
  noise_k: 2.5                 # organised scans: proud only above noise_k x the sensor's depth noise at that range
  noise_k_weak: 1.5            # a candidate failing only its raised border is retried with the pixels joined to it above this many sigma (hysteresis)
  max_vertical_extent: 1.3     # longer components are casing, not handles (m)
  max_horizontal_extent: 1.0   # (m); a push bar spans at most ~0.9 m
  max_width: 0.15              # wider across its length (in the door plane) is an object, not a handle (m)
  max_raised_border: 0.35      # share of a component's image border standing as high: part of something larger
  noise_alpha: 0.05            # organised scans: a component within what correlated noise alone raises at this probability is noise
recognition:
  method: combined             # vfh_nn (paper: chi-square k-NN) | combined (classifier)
  n_neighbors: 6
  reject_threshold: null       # chi-square distance beyond which a handle is unknown
  classifier: svc              # svc | random_forest | hist_gb
  max_vfh_points: 3000
  min_score: 0.5               # a calibrated score (library with a score calibration) below this: unknown_handle
  both_ends_share: 0.2         # a share of off-colour leaf points at each end of the handle that marks both ends mounted: not a lever (null: off)
parameters:
  rule: template               # paper | template
  alpha: 0.3                   # grasp point at alpha * length from the free end, 0.2 < alpha < 0.5
  cuboid: door_aligned         # door_aligned | obb (fit_cuboid)
  front_percentile: 90.0       # the handle box's front face at this percentile of the standoff (noise-robust)
  template_neighbors: 6
  template_size_quantile: 0.05 # knobs beyond the library's sizes (this quantile to 1 - it) scale the templates' depths
  lever_hub: false             # a lever's hub at the entries' distance from its root end, not their fraction of its length
  noise_depth: true            # the entries' depth offsets moved from their depth noise to the scan's
  noise_depth_bins: 8          # bins of the entries along their noise whose medians give that move
  knob_ray_neighbours: 12      # a knob's axis fitted to its points smoothed along their rays over this many neighbours (0: raw)
  offsets: {}
