# CMTP-NS (ablation): never stops; plans run 20 steps, so only oracle success counts.
# Trained with teacher forcing on both map kinds (AG and predefined) of the cpu-preset dataset;
# the node encoder is pretrained on the train houses first if models/features/pretrained-cpu.pt
# is missing. The cpu preset uses lr 1e-3 (the paper's 2e-5 is for 10k episodes and batch 16).
#   topovln data build --preset cpu --out data/topovln-cpu
#   topovln run recipes/planner_cmtp_ns.yaml
job: planner_train
name: planner_cmtp_ns
preset: cpu
seed: 0
tracking: {backends: [csv, wandb]}
dataset: data/topovln-cpu
maps_cache: cache/maps
map_kind: both
planner: {variant: cmtp_ns}
select: best      # the epoch of best val_seen SR (OS for cmtp_ns); never val_unseen
export: models/planner/cmtp_ns.pt
