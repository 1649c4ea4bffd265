# The paper's training procedure and trunk (section 3): ResNet-50 from ImageNet weights, 256 -> 224 crops,
# 20 epochs, Adam 1e-4 decayed tenfold halfway. Needs torchvision's ImageNet file in its cache
# (nothing is downloaded); the gpu preset is the same procedure from the packaged
# EfficientNet-Lite0 ImageNet trunk instead (training/config.py).
preset: gpu
name: paper
model:
  backbone: resnet50
  weights: imagenet
