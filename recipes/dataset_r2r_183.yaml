# The R2R-scale benchmark with three times the train houses and train paths (183 houses: 32.5k
# train episodes), the same val_unseen and test houses and episodes as data/topovln-r2r (their
# ids aside: house seeds and random streams are per split and house):
# the data-scaling point of the README's Table 1 (planners trained for the same steps).
# The 61 houses of data/topovln-r2r are the first 61 here (their maps come from cache/maps).
# Train planners on it with data/topovln-r2r's node encoder (encoder_dataset=data/topovln-r2r).
#   topovln run recipes/dataset_r2r_183.yaml
job: dataset
name: dataset_r2r_183
preset: cpu
seed: 0
tracking: {backends: [csv, wandb]}
out: data/topovln-r2r-183
workers: 2
dataset:
  maps_cache: cache/maps
  train_houses: 183
  val_unseen_houses: 11
  test_houses: 18
  train_paths: 10818
  val_seen_paths: 260
  val_unseen_paths: 613
  test_paths: 1136
