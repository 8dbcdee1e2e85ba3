# CMTP-NS (ablation): never stops; plans run 20 steps, so only oracle success counts.
# Trained with teacher forcing on both map kinds (AG and predefined) of the R2R-scale benchmark
# (61 train houses, 10.8k episodes); node features from the encoder that
# recipes/features_pretrain.yaml pretrains (pretrained first here if its file is missing).
#   topovln run recipes/dataset_r2r.yaml
#   topovln run recipes/features_pretrain.yaml
#   topovln run recipes/planner_cmtp_ns.yaml
job: planner_train
name: planner_cmtp_ns
preset: cpu
seed: 0
tracking: {backends: [csv, wandb]}
dataset: data/topovln-r2r
maps_cache: cache/maps
map_kind: both
planner: {variant: cmtp_ns}   # the cpu preset: no dropout
select: best      # the epoch of best val_seen SR (OS for cmtp_ns); never val_unseen
export: models/planner/cmtp_ns.pt
