# Train the hierarchical controller's C_high: offline expert stage, then online DAgger (beta = 0.75^i).
#   topovln run recipes/controller_dagger.yaml                       # cpu preset, ~45 min on 2 cores
#   topovln run recipes/controller_dagger.yaml resume=runs/controller_dagger-<time>   # continue a run
job: controller_dagger
name: controller_dagger
preset: cpu
seed: 0
tracking: {backends: [csv, wandb]}
resume: null
export: models/controller/cpu.pt    # read by recipes/vln_eval.yaml
train_scenes: [0, 1, 2, 3, 4, 5]
eval_scenes: [0, 1]
workers: 2
envs_per_worker: 3
frames_per_batch: 240
offline_samples: 24000
iterations: 4
samples_per_iteration: 6000
beta_decay: 0.75
offline_epochs: 4
epochs: 1
batch_size: 64
lr: 0.001
buffer_size: 48000
eval_episodes: 3
torch_threads: 1
env:
  maps_dir: cache/maps
  task_probs: [0.2, 0.4, 0.4]     # pointgoal, ag, predefined
  nav: {max_steps: 300, sim: {sliding: true}}
  expert: {lookahead: 1.0}
controller: {sigma2: 3.0, localisation_threshold: 0.5}
