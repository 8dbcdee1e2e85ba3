# Table 1: every planner on AG and predefined maps, val_seen and val_unseen, plans executed by
# teleporting along their nodes (SR / OS / NE at 3 m, 95% intervals), plus cross-modal
# attention pictures of CMTP on val_unseen episodes. Train the five models first:
#   for m in cmtp cmtp_bce cmtp_r cmtp_ns gnn; do topovln run recipes/planner_$m.yaml; done
#   topovln run recipes/planner_eval.yaml
# The run directory gets results.json, table.md, plans.json and images/attention/.
job: planner_eval
name: planner_eval
seed: 0
tracking: {backends: [csv, wandb]}
dataset: data/topovln-r2r
maps_cache: cache/maps
models:
  - {name: GNN, checkpoint: models/planner/gnn.pt}
  - {name: CMTP, checkpoint: models/planner/cmtp.pt}
  - {name: CMTP-BCE, checkpoint: models/planner/cmtp_bce.pt}
  - {name: CMTP-R, checkpoint: models/planner/cmtp_r.pt}
  - {name: CMTP-NS, checkpoint: models/planner/cmtp_ns.pt}
kinds: [ag, predefined]
splits: [val_seen, val_unseen]
attention_model: CMTP
attention_episodes: 4
attention_split: val_unseen
attention_kind: ag
