#!/usr/bin/env bash
# The device-machine figures of the open issues in one call (a start costs minutes):
# the report on the three big scenes at 1920x1080 (oracle figures, ray workloads, the
# monastery's views, the wide CPU BVHs at all threads), the compressed wide BVH's
# traversal sweep, the kd-tree's cost constant on the GPU, the CPU A/B against Embree
# at one and at all threads (AB_RUNS; `noavx` adds the portable box test), the kd-tree
# build with and without its chunked top levels, and the build table at 10^6 and 10^7
# triangles. Each step has its own time limit so that whatever ran comes back in one
# archive.
#   here:   bash scripts/gpu-report.sh pack
#   there:  bash scripts/device-figures.sh OUTDIR [REPORT_S CWBVH_S]
# A shorter call: REPORT_SCENES, CWBVH_SCENES, KDCOST_SCENES, KDCOST_S, KDPAR_SCENES, KDPAR_S, AB_RUNS
# ("avx avx16"), AB_WORKLOADS, AB_S, GPUBUILD_S, GPUBUILD_SIZES ("100000,1000000") and
# BUILD_RUNS ("1000000:15 10000000:60", size:seconds; "" for none) override the defaults.
set -uo pipefail
cd "$(dirname "$0")/.."
out=${1:?OUTDIR}
report_s=${2:-220}; cwbvh_s=${3:-35}
mkdir -p "$out"
# with CHECKPOINT=FILE.tar.xz, the outputs so far are packed there after every step, so a
# call cut off by its time limit still brings back what ran
checkpoint() { [ -n "${CHECKPOINT:-}" ] && tar -cJf "$CHECKPOINT" -C "$(dirname "$out")" "$(basename "$out")" || true; }
[ -f .gl/use.sh ] && . .gl/use.sh
tar -xJf .dev/bin.tar.xz -C .dev
tar -xJf .dev/embree.tar.xz
tar -xJf .dev/assets.tar.xz
export LD_LIBRARY_PATH=$PWD/.embree ACCEL_FONT=$PWD/.dev/DejaVuSans.ttf ACCEL_ASSETS=$PWD/.assets
{ nvidia-smi --query-gpu=name,driver_version,clocks.max.sm --format=csv,noheader; nproc; lscpu | grep 'Model name'; date -u; } > "$out/machine.txt" 2>&1
# GPU steps first, while the clock is up from the start; the CPU runs and the report after
# the GPU LBVH builder against the CPU bvh (fast and quality presets), with the twin
# check (NOTES.md v15); the dragon and the spheres (#15's trace target)
timeout -k 10 "${GPUBUILD_S:-75}" ./.dev/bin/gpu_build_time --scenes dragon \
  --sizes "${GPUBUILD_SIZES:-100000,1000000,10000000}" --reps 10 \
  --out "$out/gpu_build.json" > "$out/gpu_build.txt" 2>&1
echo "gpu_build rc $?" >> "$out/machine.txt"
checkpoint
timeout -k 10 "$cwbvh_s" ./.dev/bin/cwbvh_time --size 1920x1080 --reps 10 \
  --scenes "${CWBVH_SCENES:-dragon,sphere:1000000,sphere:10000000}" \
  --methods gpu-cast:bvh,gpu-cast:cwbvh --wg 8x8,8x4 --order row --out "$out/cwbvh.json" > "$out/cwbvh.txt" 2>&1
echo "cwbvh rc $?" >> "$out/machine.txt"
checkpoint
# the kd-tree on the GPU: its triangle-test cost (old default 1.5 against 0.5, 0.5
# repeated so a clock ramp shows as a spread), each with the small nodes on bit sets
# (the default, 64) and with the exact tree (0)
timeout -k 10 "${KDCOST_S:-45}" ./.dev/bin/kd_cost_time --size 1920x1080 --reps 10 \
  --scenes "${KDCOST_SCENES:-dragon,elephant,sphere:1000000}" --costs 0.5,1.5,0.5 --small-nodes 64,0 \
  --out "$out/kd_cost.json" > "$out/kd_cost.txt" 2>&1
echo "kd_cost rc $?" >> "$out/machine.txt"
checkpoint
for v in ${AB_RUNS-avx avx16}; do
  t=1; [ $v = avx16 ] && t=$(nproc)
  if [ $v = noavx ]; then export ACCEL_NO_AVX=1; fi
  timeout -k 5 "${AB_S:-20}" ./.dev/bin/cpu_trace_ab --scenes dragon,elephant --size 1920x1080 \
    --kinds bvh8,bvh8-packet,bvh4,bvh --threads $t \
    --workloads "${AB_WORKLOADS:-primary,diffuse,shadow}" > "$out/cpu_trace_ab_$v.txt" 2>&1
  unset ACCEL_NO_AVX
  checkpoint
done
# the kd-tree's top levels in parallel chunks or not, at all threads (the same tree:
# the hashes must agree; NOTES.md v29), alternating
timeout -k 5 "${KDPAR_S:-40}" ./.dev/bin/kd_build_time --scenes "${KDPAR_SCENES:-sphere:1000000,sphere:10000000}" \
  --reps 3 --chunks-above max,131072 > "$out/kd_par.txt" 2>&1
echo "kd_par rc $?" >> "$out/machine.txt"
checkpoint
for n in ${BUILD_RUNS-1000000:15 10000000:60}; do s=${n#*:}; n=${n%:*}
  timeout -k 10 "$s" ./.dev/bin/bench build --scene "sphere:$n" --json > "$out/build_$n.json" 2> "$out/build_$n.log"
  echo "build $n rc $?" >> "$out/machine.txt"
  checkpoint
done
# SIGINT: the report writes what it gathered if it runs out of time
timeout -s INT -k 20 "$report_s" ./.dev/bin/bench --assets .assets report \
  --scenes "${REPORT_SCENES:-dragon,elephant,samurai_monastry}" --rounds 2 --reps 1 --warmup 1 --no-stress \
  --sweep-max 1000 --workload-views base --out "$out/report" > "$out/report.log" 2>&1
echo "report rc $?" >> "$out/machine.txt"
checkpoint
date -u >> "$out/machine.txt"
# the issues' target figures in one page (scripts/device-summary.py reads what ran)
command -v python3 > /dev/null && python3 scripts/device-summary.py "$out" > "$out/summary.md" 2>&1
checkpoint
