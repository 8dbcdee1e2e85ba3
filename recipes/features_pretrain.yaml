# Pretrain the node encoder (the cpu preset's circular CNN) on the R2R-scale benchmark's 61 train
# houses: views at every map node plus random navigable points, labelled by the simulator (room
# type, visible object categories); val_unseen houses' map nodes are the held-out views. The
# planners read their node features from this file (recipes/planner_*.yaml).
#   topovln run recipes/dataset_r2r.yaml
#   topovln run recipes/features_pretrain.yaml
job: features_pretrain
name: features_pretrain
preset: cpu
seed: 0
tracking: {backends: [csv, wandb]}
dataset: data/topovln-r2r
maps_cache: cache/maps
features:
  encoder_path: models/features/pretrained-r2r.pt
  extra_views_per_house: 50
  epochs: 5
