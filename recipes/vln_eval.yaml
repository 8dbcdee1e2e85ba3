# Table 3: the integrated agents, instruction -> plan -> controller -> STOP, on both map kinds and
# both val splits (VLN-CE rules: STOP or 500 actions, success within 3 m, sliding along walls),
# beside VLN-CE's end-to-end agents (no map: they run once, on the first kind's episodes).
# Train the parts first (planners: recipes/planner_*.yaml export models/planner/*.pt; the
# controller: recipes/controller_dagger.yaml exports models/controller/cpu.pt; the end-to-end
# agents: recipes/e2e_seq2seq.yaml, recipes/e2e_cma.yaml export models/e2e/*.pt), then:
#   topovln run recipes/vln_eval.yaml
#   topovln run recipes/vln_eval.yaml episodes=20 splits=[val_unseen]     # a quick look
#   topovln run recipes/vln_eval.yaml episode_stride=15 splits=[val_unseen]   # every 15th episode
#   topovln run recipes/vln_eval.yaml collector.backend=ray workers=16     # on Ray actors
# The run directory gets results.json, table.md, predictions/ (VLN-CE leaderboard format),
# images/vln/ and videos/vln/. Rows with shortest_path or expert use privileged information:
# they are diagnostics, marked in table.md.
job: vln_eval
name: vln_eval
seed: 0
tracking: {backends: [csv, wandb]}
dataset: data/topovln-r2r
maps_cache: cache/maps
agents:
  - planner: {name: gnn, checkpoint: models/planner/gnn.pt}
    controller: {name: learned, checkpoint: models/controller/cpu.pt, sigma2: 3.0}
  - planner: {name: cmtp, checkpoint: models/planner/cmtp.pt}
    controller: {name: learned, checkpoint: models/controller/cpu.pt, sigma2: 3.0}
  - planner: {name: cmtp_bce, checkpoint: models/planner/cmtp_bce.pt}
    controller: {name: learned, checkpoint: models/controller/cpu.pt, sigma2: 3.0}
  - planner: {name: cmtp_r, checkpoint: models/planner/cmtp_r.pt}
    controller: {name: learned, checkpoint: models/controller/cpu.pt, sigma2: 3.0}
  # End-to-end baselines (VLN-CE's Seq2Seq and CMA, encoders trained from scratch).
  - policy: {name: seq2seq, checkpoint: models/e2e/seq2seq.pt}
  - policy: {name: cma, checkpoint: models/e2e/cma.pt}
  # Diagnostics: the ground-truth node path and/or the plan expert.
  - planner: {name: shortest_path}
    controller: {name: learned, checkpoint: models/controller/cpu.pt, sigma2: 3.0}
  - planner: {name: cmtp, checkpoint: models/planner/cmtp.pt}
    controller: {name: expert}
  - planner: {name: shortest_path}
    controller: {name: expert}
kinds: [ag, predefined]
splits: [val_seen, val_unseen]
workers: 2
pictures: 2
videos: 1
threads: 1          # the policy's torch threads (each worker's, with the agents in the workers)
inference: auto     # workers: each env worker runs its agent copy (auto on the CPU); driver: batched here (auto on a GPU)
collector: {backend: local}   # or ray: one Ray actor per worker (see README "Collection on Ray")
