# Table 1 again with the neighbours-only option at decoding time: every next node must be an
# out-neighbour of the last one (PlannerConfig.neighbours_only). The mask changes no weights, so
# the models trained by recipes/planner_cmtp*.yaml are decoded with it as they are.
#   topovln run recipes/planner_eval_neighbours.yaml
job: planner_eval
name: planner_eval_neighbours
seed: 0
tracking: {backends: [csv, wandb]}
dataset: data/topovln-r2r
maps_cache: cache/maps
models:
  - {name: CMTP+nbr, checkpoint: models/planner/cmtp.pt, neighbours_only: true}
  - {name: CMTP-BCE+nbr, checkpoint: models/planner/cmtp_bce.pt, neighbours_only: true}
  - {name: CMTP-R+nbr, checkpoint: models/planner/cmtp_r.pt, neighbours_only: true}
  - {name: CMTP-NS+nbr, checkpoint: models/planner/cmtp_ns.pt, neighbours_only: true}
kinds: [ag, predefined]
splits: [val_seen, val_unseen]
attention_model: CMTP+nbr
attention_episodes: 4
attention_split: val_unseen
attention_kind: ag
