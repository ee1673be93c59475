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
  cargo build --release -p bench --example tiled_sizes --example cwbvh_time --example cpu_trace_ab --example gpu_build_time --example kd_cost_time --example kd_build_time
  rm -rf .dev && mkdir -p .dev/bin .assets
  cp ../shared/assets/*.obj .assets/
  strip -o .dev/bin/bench target/release/bench
  for e in tiled_sizes cwbvh_time cpu_trace_ab gpu_build_time kd_cost_time kd_build_time; do strip -o .dev/bin/$e target/release/examples/$e; done
  # packed: the device call's tree (tracked files and carry) must stay under 64 MiB
  tar -cJf .dev/bin.tar.xz -C .dev bin && rm -r .dev/bin
  tar -cJf .dev/embree.tar.xz .embree
  tar -cJf .dev/assets.tar.xz .assets
  cp /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf .dev/
  ls -la .dev
  ;;
run)
  out=${2:?OUTDIR}
  shift 2
  [ -f .gl/use.sh ] && . .gl/use.sh
  tar -xJf .dev/bin.tar.xz -C .dev
  tar -xJf .dev/embree.tar.xz
  tar -xJf .dev/assets.tar.xz
  export LD_LIBRARY_PATH=$PWD/.embree ACCEL_FONT=$PWD/.dev/DejaVuSans.ttf ACCEL_ASSETS=$PWD/.assets
  nvidia-smi --query-gpu=name,driver_version --format=csv,noheader || true
  date -u
  # SIGINT: the report writes what it gathered if it runs out of time
  timeout -s INT -k 20 "${REPORT_LIMIT_S:-470}" ./.dev/bin/bench --assets .assets report --stress-size "${STRESS_SIZE:-640x360}" --out "$out" "$@" 2>&1 | grep -v XDG_RUNTIME
  [ "${TILED_LIMIT_S:-90}" = 0 ] || timeout -k 10 "${TILED_LIMIT_S:-90}" ./.dev/bin/tiled_sizes --scenes cornell,dragon,elephant > "$out/tiled_sizes.md" 2> >(grep -v XDG_RUNTIME >&2)
  ;;
*)
  echo "usage: $0 pack | run OUTDIR [report args...]" >&2
  exit 2
  ;;
esac
