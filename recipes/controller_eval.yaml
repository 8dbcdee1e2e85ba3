# The controller's success at following plans (the paper's Table 2): point goals and random AG /
# predefined plans, seen and unseen houses, unbiased and sigma^2 in {5, 3, 2}; writes results.json.
#   topovln run recipes/controller_eval.yaml checkpoint=runs/controller_dagger-<time>/controller.pt
# Diagnostics: oracle=localisation (privileged k), oracle=controller (the expert's directions and
# localisation in place of C_high: what the rest of the pipeline allows); rotation_ensemble=8
# (and mirror_ensemble=true: each rotation also read mirrored);
# low_level=clearance (C_low keeps off what the depth shows in the way; the paper's: facing),
# low_level=clearance_memory (and off where it bumped lately: what lies below the view);
# low_level=clearance_memory_moved (that memory counted down only by FORWARDs that moved);
# sector_samples=3000 (C_high alone on fresh expert samples, seen against unseen houses;
# episodes=0 skips the tasks).
job: controller_eval
name: controller_eval
preset: cpu
seed: 0
tracking: {backends: [csv, wandb]}
checkpoint: runs/controller_dagger/controller.pt
seen_scenes: [0, 1]
unseen_scenes: [10000, 10001]
episodes: 10
sigma2s: [null, 5, 3, 2]
backend: parallel
pictures: 1
env:
  maps_dir: cache/maps
