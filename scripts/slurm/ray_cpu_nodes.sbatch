#!/usr/bin/env bash
# A Ray cluster on Slurm CPU nodes for DAgger collection (the collector's `backend: ray`): the
# first node runs the Ray head, every other node a Ray worker; the job holds the nodes until it
# is cancelled or its time ends. Its address goes to ray_address.txt; point the training job at it:
#
#   sbatch scripts/slurm/ray_cpu_nodes.sbatch
#   topovln launch slurm recipes/controller_dagger.yaml --gpus-per-node 1 --partition gpu \
#       collector.backend=ray collector.ray_address=$(cat ray_address.txt) workers=64
#
# Run from the repository root, where `bash scripts/setup.sh` made .venv (with Ray, and with the
# Vulkan driver SAPIEN renders through on these nodes). Adjust the #SBATCH lines to the site.
#SBATCH --job-name=topovln-ray
#SBATCH --nodes=4
#SBATCH --ntasks-per-node=1
#SBATCH --cpus-per-task=32
#SBATCH --partition=cpu
#SBATCH --time=24:00:00
#SBATCH --output=slurm-%x-%j.out
set -euo pipefail

RAY=${RAY:-.venv/bin/ray}
PORT=${RAY_PORT:-6379}
mapfile -t NODES < <(scontrol show hostnames "$SLURM_JOB_NODELIST")
HEAD=${NODES[0]}

srun --nodes=1 --ntasks=1 -w "$HEAD" \
  "$RAY" start --head --port="$PORT" --num-cpus="$SLURM_CPUS_PER_TASK" --block &
sleep 30  # the head must listen before the workers join
for node in "${NODES[@]:1}"; do
  srun --nodes=1 --ntasks=1 -w "$node" \
    "$RAY" start --address="$HEAD:$PORT" --num-cpus="$SLURM_CPUS_PER_TASK" --block &
done
echo "$HEAD:$PORT" > ray_address.txt
echo "Ray cluster of ${#NODES[@]} nodes at $HEAD:$PORT"
wait
