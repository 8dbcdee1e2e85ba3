# The whole topovln pipeline at laptop scale on the built-in benchmark (procedural houses):
# houses and pictures, random-walk rollouts through a TorchRL collector, then a small dataset
# (2 train houses, 1 unseen house, 24 val_unseen episodes), a CMTP planner, a C_high trained by
# DAgger, and vln_eval of CMTP + the controller on the unseen episodes, with pictures and a video,
# beside the oracle agent (ground-truth plan + expert controller, which must succeed: it checks
# the env, the maps and the metrics). It ends by printing SR and SPL. The learned agent's numbers
# at this scale (1,500 controller samples, 4 planner epochs) are a smoke test, not results (see
# the README's results section for the cpu presets).
#   bash scripts/quickstart.sh            # set-up from nothing, then this recipe
#   topovln run recipes/quickstart.yaml tracking.backends=[csv]
job: quickstart
name: quickstart
preset: null
seed: 0
tracking: {backends: [csv, wandb]}
scene_seeds: [0]
picture_points: 1
rollouts:
  pool: {scene_seeds: [0, 1], workers: 2, backend: parallel}
  frames: 200
  frames_per_batch: 50
stages:
  - recipe: recipes/dataset.yaml
    overrides:
      - out=data/quickstart
      - dataset.train_houses=2
      - dataset.val_unseen_houses=1
      - dataset.test_houses=0
      - dataset.train_paths=40
      - dataset.val_seen_paths=6
      - dataset.val_unseen_paths=8
      - dataset.test_paths=0
  - recipe: recipes/planner_cmtp.yaml
    overrides:
      - dataset=data/quickstart
      - map_kind=ag
      - features.backbone=pixels
      - epochs=4
      - export=models/quickstart/cmtp.pt
  - recipe: recipes/controller_dagger.yaml
    overrides:
      - train_scenes=[0,1]
      - eval_scenes=[0]
      - envs_per_worker=1
      - frames_per_batch=100
      - offline_samples=1500
      - iterations=1
      - samples_per_iteration=500
      - offline_epochs=3
      - buffer_size=2000
      - eval_episodes=1
      - fresh_samples=128
      - export=models/quickstart/controller.pt
  - recipe: recipes/vln_eval.yaml
    overrides:
      - dataset=data/quickstart
      - "agents=[{planner: {name: cmtp, checkpoint: models/quickstart/cmtp.pt}, controller: {name: learned, checkpoint: models/quickstart/controller.pt}}, {planner: {name: shortest_path}, controller: {name: expert}}]"
      - kinds=[ag]
      - splits=[val_unseen]
