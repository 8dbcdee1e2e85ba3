# Train VLN-CE's cross-modal attention (CMA) end-to-end agent with DAgger (beta = 0.75^i, aggregated episodes,
# inflection-weighted cross-entropy) on the R2R-scale benchmark; the same collectors, buffer and resume
# code as the controller's DAgger. Encoders trained from scratch (no pretrained weights here).
#   topovln run recipes/e2e_cma.yaml                         # cpu preset, ~15 min on 2 cores
#   topovln run recipes/e2e_cma.yaml resume=runs/e2e_cma-<time>   # continue a run
# Its rows in Table 3: recipes/vln_eval.yaml (policy: {name: cma, ...}).
job: e2e_dagger
name: e2e_cma
preset: cpu
seed: 0
tracking: {backends: [csv, wandb]}
export: models/e2e/cma.pt
dataset: data/topovln-r2r
maps_cache: cache/maps
agent: {variant: cma}
