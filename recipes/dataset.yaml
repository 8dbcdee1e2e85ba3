# VLN-CE-format episode dataset (train, val_seen, val_unseen, test) over procedural houses:
# R2R-style paths, generated grounded instructions, expert ground truth, node paths in the AG and
# predefined maps, and DIR/card.json. The cpu preset (6 train houses: 252 train and 72 val_seen
# episodes; 2 val_unseen and 2 test houses: 84 episodes each) builds in minutes on two cores;
# "paper" is R2R scale. Keys under `dataset` override the preset (see topovln.data.config).
#   topovln run recipes/dataset.yaml
#   topovln run recipes/dataset.yaml dataset.train_houses=2 dataset.train_paths=20
#   topovln run recipes/dataset.yaml preset=paper out=data/topovln-paper
job: dataset
name: dataset
preset: cpu
seed: 0
tracking: {backends: [csv, wandb]}
out: data/topovln-cpu
dataset:
  maps_cache: cache/maps
