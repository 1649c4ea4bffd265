# The cpu preset before issue 28: ResNet-18 trained from scratch, 10 epochs of batch 32 (about
# 60 optimiser steps per Table 1 run at the small scale), random crops and flips, BatchNorm
# re-estimated after training. Kept to compare with (docs/decisions.md, "Training that converges
# (issue 28)").
preset: cpu
name: scratch
model:
  backbone: resnet18
  weights: none
  freeze_trunk: false
  spatial_grid: 0
  trunk_stride: 32
train:
  lr: 0.0001
  steps: 0
  select_every: 0
  epochs: 10
