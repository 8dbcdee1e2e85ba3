# Agent-generated (AG) and designer (predefined) topological maps of a few houses, with their
# statistics and pictures. Maps are cached in cache_dir and rebuilt only when their inputs change.
#   topovln run recipes/maps.yaml scene_seeds=[0,1,2,3]
job: maps
name: maps
preset: cpu
seed: 0
tracking: {backends: [csv, wandb]}
scene_seeds: [0, 1, 2]
cache_dir: cache/maps
maps:
  kinds: [ag, predefined]
  exploration: {n_trajectories: 10, waypoints_per_trajectory: 5}
  reachability: {d_sp: 4.0, p_sparse: 0.0, p_merge: 0.5}
  coverage_radius: 2.0
