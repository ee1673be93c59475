#!/usr/bin/env bash
# The reproducibility check of reports/<card>-repro (issue 12), on the device machine:
# two full default `bench report` runs back to back and `bench repro` between them,
# detached (setsid) so that it can outlast one device call; `wait` polls for the end.
#   there:  bash scripts/device-repro.sh start OUTDIR ; bash scripts/device-repro.sh wait OUTDIR SECONDS
set -uo pipefail
cd "$(dirname "$0")/.."
out=${2:?OUTDIR}
case "${1:-}" in
start)
  [ -f .gl/use.sh ] && . .gl/use.sh
  tar -xJf .dev/bin.tar.xz -C .dev
  tar -xJf .dev/embree.tar.xz
  tar -xJf .dev/assets.tar.xz
  mkdir -p "$out"
  export LD_LIBRARY_PATH=$PWD/.embree ACCEL_FONT=$PWD/.dev/DejaVuSans.ttf ACCEL_ASSETS=$PWD/.assets
  # The runs are a script of their own (no quoting inside quoting: a first version of
  # this wrote both runs into one folder named 'run$i').
  cat > "$out/runs.sh" <<'RUNS'
set -u
out=$1
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader > "$out/card.txt"
for i in 1 2; do
  date -u > "$out/run$i.start"
  ./.dev/bin/bench --assets .assets report --out "$out/run$i" > "$out/run$i.log" 2>&1
  date -u > "$out/run$i.end"
done
./.dev/bin/bench repro "$out/run1" "$out/run2" --markdown "$out/repro.md" > "$out/repro.log" 2>&1
echo $? > "$out/repro.rc"
touch "$out/done"
RUNS
  setsid bash "$out/runs.sh" "$out" < /dev/null > "$out/driver.log" 2>&1 &
  ;;
wait)
  limit=${3:-560}
  t=0
  while [ ! -e "$out/done" ] && [ "$t" -lt "$limit" ]; do sleep 5; t=$((t + 5)); done
  ls "$out"; tail -2 "$out"/run*.log 2>/dev/null | grep -v XDG_RUNTIME
  [ -e "$out/done" ] && echo DONE || echo RUNNING
  ;;
esac
