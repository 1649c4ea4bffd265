"""Grasp-outcome models of Calandra et al. (2017), sections 3 and 6.1
(docs/decisions.md, "Grasp-outcome models and Table 1").

    config.py      the cpu and gpu presets, the named files in configs/ (tiny, tiny-trained,
                   scratch, paper) and validation; config_merge.py merges YAML and --set onto them
    transforms.py  the crop about the grasp from the camera geometry, resize, random / centre crop, flip
    dataset.py     GraspDataset streaming trials from the HDF5 shards; the seeded epoch sampler
    cache.py       optional memory-mapped cache of the resized frames
    pretrained.py  the packaged ImageNet trunk (EfficientNet-Lite0), its file pinned by SHA-256
    trunk_cache.py a frozen trunk's features, computed once per dataset and shared by the runs
    models.py      GraspNet: a trunk per modality, features into a two-layer head
    train.py       one training run: its steps, checkpoints and metrics; epochs.py training by
                   epochs; frozen.py a frozen trunk's head fitted for a step budget with model
                   selection; machine.py the device, torchrun's processes, the machine record
    evaluate.py    predictions, accuracy, chance, mean and standard error
    calibration.py the held-out temperature and the reliability diagrams' numbers
    splits.py      object-wise k-fold cross-validation of the training objects
    svm.py         the indentation-feature linear SVM
    ceiling.py     vision's ceiling: a random forest on the simulator's camera-visible truth (a reference)
    table1.py      every Table 1 row over the folds (table1_rows.py the rows, table1_results.py
                   table1.json and the paired comparisons, table1_markdown.py table1.md,
                   table1_plots.py the plots)
    depth_geometry.py  the scripted depth-geometry row (not in the paper)
    checkpoint.py  checkpoints as data: safetensors weights and JSON, never unpickled
    launch.py      a run in N processes through torchrun; remote.py runs on Ray's nodes
    synthetic.py   learnable synthetic datasets in the collection format
    variants.py    the Table 1 networks (drake_grasp/variants.py's registry: inputs, label, group; no torch)
    scorer.py      a trained network as grasp selection's scorer (drake_grasp.selection.scorer)
    tensorboard_log.py  TensorBoard event files beside each run's metrics.json (optional extra)

The commands `drake-grasp train` and `drake-grasp table1` are drake_grasp/commands/train.py.
Training imports no pydrake: datasets come through drake_grasp.dataset, the rig's camera
geometry from drake_grasp.rig (tests/test_architecture.py checks both).

Deviations from the paper, each with its reason (docs/decisions.md, "ImageNet-initialised trunks
(issue 28)"):
- ImageNet initialisation from the one trunk a package ships with its weights (EfficientNet-Lite0);
  the paper's ResNet-50 ImageNet weights are in no installable package and nothing is downloaded.
- The cpu preset freezes that trunk and trains the heads for a budget of optimiser steps with
  model selection on held-out objects, so Table 1 fits in minutes on 2 cores; the gpu preset
  fine-tunes it at 256 -> 224 px for the paper's 20 epochs.
- Both frames of a modality in one trial share one random crop and flip (unspecified in the paper).
- Batch size and the head widths are not given in the paper; they are config fields.
"""
