#!/usr/bin/env bash
# Idempotent set-up for topovln: system packages (Vulkan for SAPIEN), a .venv in the repo, the
# project installed into it. Quick when everything is already in place.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
VENV="$ROOT/.venv"
STAMP="$VENV/.topovln-setup"
TORCH_VERSION=2.13.0
log() { printf '[setup] %s\n' "$*" >&2; }

as_root() { if [ "$(id -u)" = 0 ]; then "$@"; elif command -v sudo >/dev/null; then sudo "$@"; else
  log "need root to run: $*"; exit 1; fi; }

have_gpu_vulkan_driver() {
  # An NVIDIA (or other vendor) ICD means a real GPU driver: leave the system alone.
  ls /usr/share/vulkan/icd.d/nvidia_icd.json /etc/vulkan/icd.d/nvidia_icd.json >/dev/null 2>&1
}

lavapipe_ok() {
  # Mesa >= 23 lavapipe supports the descriptor indexing SAPIEN needs (Debian 12's 22.3 does not).
  local v
  v=$(dpkg-query -W -f='${Version}' mesa-vulkan-drivers 2>/dev/null || true)
  [ -n "$v" ] && dpkg --compare-versions "$v" ge 23 && dpkg-query -W libvulkan1 >/dev/null 2>&1
}

setup_vulkan() {
  if have_gpu_vulkan_driver; then log "GPU Vulkan driver found; system left alone"; return; fi
  if lavapipe_ok; then return; fi
  if ! command -v apt-get >/dev/null; then
    log "no Vulkan driver and no apt-get: install Mesa >= 23 lavapipe (mesa-vulkan-drivers) by hand"; exit 1
  fi
  log "installing Mesa lavapipe from bookworm-backports"
  local src=/etc/apt/sources.list.d/topovln-backports.sources
  if ! grep -rqs "bookworm-backports" /etc/apt/sources.list /etc/apt/sources.list.d/; then
    local uri
    uri=$(awk '/^URIs:/ && /debian\/?$/ {print $2; exit}' /etc/apt/sources.list.d/debian.sources 2>/dev/null || true)
    uri=${uri:-http://deb.debian.org/debian}
    printf 'Types: deb\nURIs: %s\nSuites: bookworm-backports\nComponents: main\nSigned-By: /usr/share/keyrings/debian-archive-keyring.gpg\n' \
      "$uri" | as_root tee "$src" >/dev/null
  fi
  as_root apt-get update -qq
  DEBIAN_FRONTEND=noninteractive as_root apt-get install -y -qq -t bookworm-backports \
    mesa-vulkan-drivers libvulkan1 >/dev/null
  lavapipe_ok || { log "lavapipe install failed"; exit 1; }
}

setup_venv() {
  local want
  want=$(cat pyproject.toml scripts/setup.sh | sha256sum | cut -c1-16)
  if [ -f "$STAMP" ] && [ "$(cat "$STAMP")" = "$want" ] && [ -x "$VENV/bin/topovln" ]; then return; fi
  [ -x "$VENV/bin/python" ] || { log "creating $VENV"; python3 -m venv "$VENV"; }
  local pip="$VENV/bin/python -m pip"
  $pip install -q --upgrade pip
  # Pin torch first: a bare 'torch' requirement could pull a multi-GB CUDA build.
  $VENV/bin/python -c "import torch, sys; sys.exit(torch.__version__.split('+')[0] != '$TORCH_VERSION')" 2>/dev/null \
    || $pip install -q "torch==$TORCH_VERSION"
  log "installing topovln into $VENV"
  $pip install -q -e ".[dev,distributed]"
  echo "$want" > "$STAMP"
}

setup_vulkan
setup_venv
