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
train:
  epochs: 2
  threads: 1  # robust on a shared 2-core machine (two OpenMP threads stall when a core is busy)
  batch_size: 8
