# A seconds-scale configuration for tests and smoke runs: the cpu preset at 32 x 32 pixels.
preset: cpu
name: tiny
data:
  rgb: {resize: 36, crop: 32}
  gelsight: {resize: 36, crop: 32}
  depth: {resize: 36, crop: 32}
  num_workers: 0
model:
  head_hidden: 64
  pose_hidden: 16
  spatial_grid: 1  # a 32 px image leaves EfficientNet-Lite0 a 1 x 1 map
train:
  steps: 30
  select_every: 10
  threads: 1  # robust on a shared 2-core machine (two OpenMP threads stall when a core is busy)
  batch_size: 8
