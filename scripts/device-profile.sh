#!/usr/bin/env bash
# Where the CPU builds and traversals spend their time on the device machine, in one
# call (#15, #17): the kd-tree build's thread scaling with its CPU time and page faults
# (kd_build_time at 1, 4, 8 and 16 threads), `perf stat` and a flat `perf` profile of it
# at 1 and at all threads (where the machine allows perf), the build table of `bvh:fast`
# and the kd-tree at 10^6 and 10^7 twice, and the CPU A/B against Embree at all threads
# with chunks of 4,096 and of 65,536 rays (the second the fairer to 16 threads: a 4,096-ray
# chunk is about 50 microseconds of work for them, so fork-join costs and the chunk's
# tail count).
#   here:   bash scripts/device-profile.sh pack      (everything it needs, in .prof/)
#   there:  bash scripts/device-profile.sh run OUTDIR   (carry .prof and .gl)
# AB_KINDS, AB_WORKLOADS and AB_CHUNKS (defaults bvh8,bvh8-packet, primary,diffuse and
# "65536 4096 65536") pick the ab
# step's structures and rays.
# STEPS (default "kd perf build ab"; "kdpar" alternates the kd-tree's chunked top levels,
# KDPAR_CHUNKS, at all threads; "kdbin" its binned top levels, KDBIN) picks the steps.
set -uo pipefail
cd "$(dirname "$0")/.."
case "${1:-}" in
pack)
  set -e # a failed build must not pack an earlier binary
  # The working tree that travels is limited (64 MiB with the tracked files), so this
  # call's own small pack: the three programs (the kd-tree example with its symbols for
  # perf, without its debug information), perf and the libraries it links that the
  # device's C library does not provide, Embree, and the two models the A/B traces.
  cargo build --release -p bench --example kd_build_time --example cpu_trace_ab
  cargo build --release -p bench
  rm -rf .prof && mkdir -p .prof/p/lib .prof/p/assets
  strip -o .prof/p/bench target/release/bench
  # OLD_BENCH=FILE: an earlier `bench` too, whose fast-preset build the build step
  # alternates with this one's (an A/B of a builder change in one run)
  [ -n "${OLD_BENCH:-}" ] && strip -o .prof/p/bench_old "$OLD_BENCH"
  # OLD_KD=FILE: an earlier kd_build_time, which the kdpar step alternates with this one
  [ -n "${OLD_KD:-}" ] && strip -o .prof/p/kd_build_time_old "$OLD_KD"
  strip -o .prof/p/cpu_trace_ab target/release/examples/cpu_trace_ab
  strip --strip-debug -o .prof/p/kd_build_time target/release/examples/kd_build_time
  cp "$(command -v perf)" .prof/p/
  ldd "$(command -v perf)" | awk '$3 ~ /^\// {print $3}' | grep -v -E '/(libc|libm|libpthread|libdl)\.so' |
    xargs -I{} cp {} .prof/p/lib/
  cp -r .embree .prof/p/embree
  cp ../shared/assets/dragon_100k.obj ../shared/assets/elephant.obj .prof/p/assets/
  tar -cJf .prof/p.tar.xz -C .prof p && rm -r .prof/p
  ls -la .prof
  exit 0
  ;;
run) out=${2:?OUTDIR} ;;
*)
  echo "usage: $0 pack | run OUTDIR" >&2
  exit 2
  ;;
esac
mkdir -p "$out"
[ -f .gl/use.sh ] && . .gl/use.sh
tar -xJf .prof/p.tar.xz -C /tmp
b=/tmp/p
export LD_LIBRARY_PATH=$b/embree ACCEL_ASSETS=$b/assets
log=$out/machine.txt
{ nvidia-smi --query-gpu=name,driver_version --format=csv,noheader; nproc; lscpu | grep -E 'Model name|Thread|Core|Socket|NUMA node\(s\)'; uname -r; date -u; cat /proc/sys/kernel/perf_event_paranoid; cat /sys/kernel/mm/transparent_hugepage/enabled /sys/kernel/mm/transparent_hugepage/defrag; } > "$log" 2>&1
all=$(nproc)
steps=${STEPS:-kd perf build ab}
step() { case " $steps " in *" $1 "*) return 0 ;; esac; return 1; }
if step kd; then
  for t in 1 4 8 "$all"; do
    RAYON_NUM_THREADS=$t timeout -k 5 60 $b/kd_build_time --scenes sphere:1000000 --reps 2 > "$out/kd_threads_$t.txt" 2>&1
    echo "kd 1e6 threads $t rc $?" >> "$log"
  done
  for t in 8 "$all"; do
    RAYON_NUM_THREADS=$t timeout -k 5 60 $b/kd_build_time --scenes sphere:10000000 --reps 2 > "$out/kd_threads_${t}_1e7.txt" 2>&1
    echo "kd 1e7 threads $t rc $?" >> "$log"
  done
fi
# the kd-tree's top levels in parallel chunks from several node sizes, alternating (the
# same tree: the hashes must agree)
if step kdpar; then
  for r in 1 2; do
    for n in 1000000:2 10000000:1; do
      for v in kd_build_time kd_build_time_old; do
        [ -x $b/$v ] || continue
        timeout -k 5 100 $b/$v --scenes "sphere:${n%:*}" --reps "${n#*:}" \
          --chunks-above "${KDPAR_CHUNKS:-max,131072,524288,2097152}" >> "$out/${v}_par_${n%:*}.txt" 2>&1
        echo "$v par ${n%:*} run $r rc $?" >> "$log"
      done
    done
  done
fi
# the kd-tree's binned top levels from several node sizes (KDBIN; `max`: none, the
# event sweep from the root), alternating: at all threads at 10^6 and 10^7, and at one
# thread at 10^6 with the trees' ray speeds (each tree's hits must be the first's)
if step kdbin; then
  bins=${KDBIN:-max,131072,32768,8192}
  for n in 1000000:3 10000000:2; do
    timeout -k 5 150 $b/kd_build_time --scenes "sphere:${n%:*}" --reps "${n#*:}" \
      --binned-above "$bins" > "$out/kd_binned_${n%:*}_$all.txt" 2>&1
    echo "kd binned ${n%:*} threads $all rc $?" >> "$log"
  done
  RAYON_NUM_THREADS=1 timeout -k 5 120 $b/kd_build_time --scenes sphere:1000000 --reps 1 \
    --binned-above "$bins" --trace 480x270 > "$out/kd_binned_1000000_1.txt" 2>&1
  echo "kd binned 1e6 threads 1 rc $?" >> "$log"
fi
if step perf && [ -x $b/perf ]; then
  # perf's libraries for the profiled example too: it needs only the C library
  pl=$b/lib:$LD_LIBRARY_PATH
  p() { LD_LIBRARY_PATH=$pl $b/perf "$@"; }
  for t in 1 "$all"; do
    RAYON_NUM_THREADS=$t LD_LIBRARY_PATH=$pl timeout -k 5 60 $b/perf stat \
      -e task-clock,context-switches,cpu-migrations,page-faults,cycles,instructions,cache-misses \
      -o "$out/kd_perfstat_$t.txt" $b/kd_build_time --scenes sphere:1000000 --reps 2 > /dev/null 2>> "$out/perf.log"
    echo "perf stat threads $t rc $?" >> "$log"
    RAYON_NUM_THREADS=$t LD_LIBRARY_PATH=$pl timeout -k 5 90 $b/perf record -F 1999 -o "/tmp/kd_$t.data" \
      $b/kd_build_time --scenes sphere:1000000 --reps 2 > /dev/null 2>> "$out/perf.log"
    echo "perf record threads $t rc $?" >> "$log"
    p report -i "/tmp/kd_$t.data" --stdio --no-children --sort dso,sym --percent-limit 0.3 > "$out/kd_perf_$t.txt" 2>> "$out/perf.log"
    p report -i "/tmp/kd_$t.data" --stdio --no-children --sort comm,dso > "$out/kd_perf_dso_$t.txt" 2>> "$out/perf.log"
  done
fi
if step build; then
  for r in 1 2; do
    for n in 1000000 10000000; do
      timeout -k 10 60 $b/bench build --scene "sphere:$n" --structures bvh:fast,kdtree > "$out/build_${n}_$r.txt" 2>&1
      echo "build $n run $r rc $?" >> "$log"
      # each row's first build too (no warm-up: what a fresh process pays)
      timeout -k 10 60 $b/bench build --scene "sphere:$n" --structures bvh:fast,kdtree --cold > "$out/build_cold_${n}_$r.txt" 2>&1
      echo "build cold $n run $r rc $?" >> "$log"
      if [ -x $b/bench_old ]; then
        timeout -k 10 30 $b/bench_old build --scene "sphere:$n" --structures bvh:fast > "$out/build_old_${n}_$r.txt" 2>&1
        echo "build_old $n run $r rc $?" >> "$log"
      fi
    done
  done
fi
if step ab; then
  for c in ${AB_CHUNKS:-65536 4096 65536}; do
    timeout -k 5 60 $b/cpu_trace_ab --scenes dragon,elephant --size 1920x1080 --threads "$all" \
      --chunk $c --kinds "${AB_KINDS:-bvh8,bvh8-packet}" --workloads "${AB_WORKLOADS:-primary,diffuse}" >> "$out/cpu_trace_ab_chunk_$c.txt" 2>&1
    echo "ab chunk $c rc $?" >> "$log"
  done
fi
date -u >> "$log"
