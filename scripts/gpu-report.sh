#!/usr/bin/env bash
# How the committed GPU reports were made, on a machine whose tree arrives without the
# set-up (the project's device machine): a stripped `bench`, the Embree library and the
# asset models travel packed in the git-ignored .dev/ (see `pack`), the Vulkan loader in
# .gl/ (../shared/gpu/fetch-gl.sh).
#   here:   bash scripts/gpu-report.sh pack
#   there:  bash scripts/gpu-report.sh run OUTDIR [report args...]
set -euo pipefail
cd "$(dirname "$0")/.."
case "${1:-}" in
pack)
  cargo build --release -p bench
  mkdir -p .dev .assets
  cp ../shared/assets/*.obj .assets/
  strip -o .dev/bench target/release/bench
  tar -cJf .dev/embree.tar.xz .embree
  tar -cJf .dev/assets.tar.xz .assets
  cp /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf .dev/
  ls -la .dev
  ;;
run)
  out=${2:?OUTDIR}
  shift 2
  [ -f .gl/use.sh ] && . .gl/use.sh
  tar -xJf .dev/embree.tar.xz
  tar -xJf .dev/assets.tar.xz
  export LD_LIBRARY_PATH=$PWD/.embree ACCEL_FONT=$PWD/.dev/DejaVuSans.ttf
  nvidia-smi --query-gpu=name,driver_version --format=csv,noheader || true
  ./.dev/bench --assets .assets report --out "$out" "$@" 2>&1 | grep -v XDG_RUNTIME
  ./.dev/bench --assets .assets stress --size 640x360 --out "$out/stress" 2>&1 | grep -v XDG_RUNTIME | tail -5
  ;;
*)
  echo "usage: $0 pack | run OUTDIR [report args...]" >&2
  exit 2
  ;;
esac
