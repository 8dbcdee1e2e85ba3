# The R2R-scale benchmark at the cpu presets' panorama size: VLN-CE R2R's house and episode
# counts (61 train houses: 10,818 train and 780 val_seen episodes; 11 val_unseen houses: 1,839;
# 18 test houses: 3,408), both map kinds. Houses are built in two processes.
#   topovln run recipes/dataset_r2r.yaml
# Its card.json's "timing" says where the time went (maps_s: exploration and map panoramas).
job: dataset
name: dataset_r2r
preset: cpu
seed: 0
tracking: {backends: [csv, wandb]}
out: data/topovln-r2r
workers: 2
dataset:
  maps_cache: cache/maps
  train_houses: 61
  val_unseen_houses: 11
  test_houses: 18
  train_paths: 3606
  val_seen_paths: 260
  val_unseen_paths: 613
  test_paths: 1136
