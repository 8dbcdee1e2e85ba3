# The R2R-scale benchmark with three times the train paths in the same 61 train houses (32.5k
# train episodes, every one of data/topovln-r2r's among them: the random streams are per split
# and house, and a house's paths come first to last), the same val_seen, val_unseen and test
# episodes as data/topovln-r2r. With recipes/dataset_r2r_183.yaml (three times the houses and
# the paths) it tells apart what more houses and what more paths do for the planners (README,
# "More training houses"). Its maps are data/topovln-r2r's (from cache/maps); train planners on
# it with that benchmark's node encoder (encoder_dataset=data/topovln-r2r).
#   topovln run recipes/dataset_r2r_61x3.yaml
job: dataset
name: dataset_r2r_61x3
preset: cpu
seed: 0
tracking: {backends: [csv, wandb]}
out: data/topovln-r2r-61x3
workers: 2
dataset:
  maps_cache: cache/maps
  train_houses: 61
  val_unseen_houses: 11
  test_houses: 18
  train_paths: 10818
  val_seen_paths: 260
  val_unseen_paths: 613
  test_paths: 1136
