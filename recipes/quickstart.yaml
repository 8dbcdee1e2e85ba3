# The whole topovln pipeline at laptop scale on the built-in benchmark (procedural houses).
#   bash scripts/quickstart.sh            # set-up from nothing, then this recipe
#   topovln run recipes/quickstart.yaml rollouts.frames=400
job: quickstart
name: quickstart
preset: null
seed: 0
tracking: {backends: [csv, wandb]}
scene_seeds: [0, 1]
picture_points: 2
rollouts:
  pool: {scene_seeds: [0, 1], workers: 2, backend: parallel}
  frames: 200
  frames_per_batch: 50
stages:
  - recipe: recipes/maps.yaml
    overrides: ["scene_seeds=[0,1]"]
  - recipe: recipes/dataset.yaml
