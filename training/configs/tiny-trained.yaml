# The tiny configuration with a trained trunk (the gpu preset's procedure at 32 px, ResNet-18 from
# scratch, epochs): tests of epoch training, BatchNorm re-estimation and torchrun.
preset: cpu
name: tiny-trained
data:
  rgb: {resize: 36, crop: 32}
  gelsight: {resize: 36, crop: 32}
  depth: {resize: 36, crop: 32}
  num_workers: 0
model:
  backbone: resnet18
  weights: none
  freeze_trunk: false
  spatial_grid: 0
  trunk_stride: 32
  head_hidden: 64
  pose_hidden: 16
train:
  lr: 0.0001
  steps: 0
  select_every: 0
  epochs: 2
  threads: 1  # robust on a shared 2-core machine (two OpenMP threads stall when a core is busy)
  batch_size: 8
