# GNN baseline: classifies the goal node (instruction as the global feature), then plans the
# shortest path to it.
# Trained with teacher forcing on both map kinds (AG and predefined) of the R2R-scale benchmark
# (61 train houses, 10.8k episodes); node features from the encoder that
# recipes/features_pretrain.yaml pretrains (pretrained first here if its file is missing).
#   topovln run recipes/dataset_r2r.yaml
#   topovln run recipes/features_pretrain.yaml
#   topovln run recipes/planner_gnn.yaml
job: planner_train
name: planner_gnn
preset: cpu
seed: 0
tracking: {backends: [csv, wandb]}
dataset: data/topovln-r2r
maps_cache: cache/maps
map_kind: both
# dropout 0.1 (the cpu preset: 0, CMTP's setting): how the GNN of Table 1 was trained
planner: {variant: gnn, dropout: 0.1}
select: best      # the epoch of best val_seen SR (OS for cmtp_ns); never val_unseen
export: models/planner/gnn.pt
