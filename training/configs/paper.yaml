# The paper's recipe exactly (section 3): ResNet-50 from ImageNet weights, 256 -> 224 crops,
# 20 epochs, Adam 1e-4 decayed tenfold halfway. Needs torchvision's ImageNet file in its cache
# (nothing is downloaded); the gpu preset is the same from scratch.
preset: gpu
name: paper
model:
  weights: imagenet
