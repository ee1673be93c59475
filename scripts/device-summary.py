#!/usr/bin/env python3
"""The open issues' target figures from one `scripts/device-figures.sh` output folder.

    python3 scripts/device-summary.py OUTDIR

Reads what the run left (a step that timed out or failed is reported as missing, never
guessed): the build tables at 10^6 and 10^7 (`bvh:fast` against Embree, the kd-tree
against `bvh:fast`), the GPU builder (build time, trace against the CPU trees), the
kd-tree's cost constant on the GPU, the GPU casters' primary-ray times (the dragon's
best, the sphere growth), and the CPU traversal ratios at one and all threads.
Every ratio is between rows of the same run.
"""

import json
import os
import re
import sys


def load(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError) as e:
        print(f"  missing: {os.path.basename(path)} ({e.__class__.__name__})")
        return None


def builds(out):
    print("## Builds (bench build --scene sphere:N, all threads)")
    for n in ("1000000", "10000000"):
        d = load(os.path.join(out, f"build_{n}.json"))
        if not d:
            continue
        rows = {r["structure"]: r for r in d["rows"]}
        emb, fast, kd = rows.get("embree"), rows.get("bvh:fast"), rows.get("kdtree")
        line = f"- {d['triangles']:,} triangles, {d.get('threads', '?')} threads:"
        for name, r in rows.items():
            line += f" {name} {r['build_ms']:.0f} ms;"
        print(line)
        if emb and fast:
            print(f"  - bvh:fast / Embree Mtris/s: {fast['mtris_per_s'] / emb['mtris_per_s']:.2f}x (target >= 1.0)")
        if kd and fast:
            print(f"  - kdtree / bvh:fast build time: {kd['build_ms'] / fast['build_ms']:.1f}x (target <= 5)")


def gpu_builder(out):
    print("## GPU builder (gpu_build_time)")
    rows = load(os.path.join(out, "gpu_build.json"))
    for r in rows or []:
        q = r.get("trace_vs_cpu_bvh_quality")
        print(
            f"- {r.get('scene', '')} {r['triangles']:,} {r['tree']}: build {r['build_ms']:.2f} ms"
            f" ({r['mtris_per_s']:.0f} Mtris/s, {r['build_clock']}), trace {r['trace_ms_median']:.3f} ms,"
            f" x fast {r['trace_vs_cpu_bvh']:.3f}" + (f", x quality {q:.3f}" if q else "")
            + (f"; {r['check']}" if r.get("check") else "")
        )
    print("  (targets: GPU build at 10^7 <= 40 ms; trace within 1.3x of the CPU-built tree on the dragon and 10^6 sphere)")


def kd_cost(out):
    print("## kd-tree cost constant on the GPU (kd_cost_time)")
    for r in load(os.path.join(out, "kd_cost.json")) or []:
        print(
            f"- {r['scene']} cost {r['intersect_cost']}, small nodes {r.get('small_nodes', 0)}:"
            f" {r['nodes']:,} nodes, render median"
            f" {r['render_ms_median']:.4f} ms ({r['clock']}, {r['discarded_samples']} discarded),"
            f" {r['errors_vs_embree']} errors vs Embree"
        )


def cwbvh(out):
    print("## GPU casters, primary rays (cwbvh_time)")
    rows = load(os.path.join(out, "cwbvh.json")) or []
    best = {}
    for r in rows:
        wg = "x".join(str(x) for x in r["workgroup"])
        print(
            f"- {r['scene']} {r['width']}x{r['height']} {r['method']} wg {wg} {r['pixel_order']}:"
            f" {r['render_ms_median']:.4f} ms"
            f" ({r['clock']}, {r['discarded_samples']} discarded), {r['bytes_per_ray']:.0f} B/ray,"
            f" {r['errors_vs_embree']} errors vs Embree"
        )
        b = best.get(r["scene"])
        if b is None or r["render_ms_median"] < b["render_ms_median"]:
            best[r["scene"]] = r
    if "dragon" in best:
        b = best["dragon"]
        print(f"  - dragon best: {b['method']} {b['render_ms_median']:.4f} ms (target <= 0.17 ms)")
    spheres = sorted((r["triangles"], r) for k, r in best.items() if k.startswith("sphere:"))
    if len(spheres) >= 2:
        (n0, a), (n1, z) = spheres[0], spheres[-1]
        print(
            f"  - best gpu-cast growth {n0:,} -> {n1:,} triangles: "
            f"{z['render_ms_median'] / a['render_ms_median']:.2f}x (target <= 3x from 10^5 to 10^7)"
        )
    print("  (the diffuse-workload cwbvh / bvh ratio is in the report's workload table)")


def cpu_ab(out):
    print("## CPU traversal (cpu_trace_ab, ratio to Embree rtcIntersect1 robust)")
    for name in ("cpu_trace_ab_avx.txt", "cpu_trace_ab_avx16.txt", "cpu_trace_ab_noavx.txt"):
        path = os.path.join(out, name)
        if not os.path.exists(path):
            print(f"  missing: {name}")
            continue
        with open(path) as f:
            lines = f.read().splitlines()
        head = next((l for l in lines if "thread" in l), "?")
        print(f"- {name}: {head}")
        for l in lines:
            m = re.match(r"(\S+)\s+(\S+)\s+(\S+)\s+([\d.]+)\s+([\d.]+)\s+(\d+)$", l)
            if m and m.group(3) != "embree-robust":
                print(f"  - {m.group(1)} {m.group(2)} {m.group(3)}: {m.group(4)} Mrays/s, {m.group(5)}x")
    print("  (targets: primary >= 1.0x, diffuse >= 0.8x, at all threads)")


def kd_par(out):
    print("## kd-tree build, top levels chunked or not (kd_build_time, all threads)")
    path = os.path.join(out, "kd_par.txt")
    if not os.path.exists(path):
        print("  missing: kd_par.txt")
        return
    times, hashes = {}, {}
    # kd_build_time's rows: scene, chunks above, small nodes, build ms, nodes, refs,
    # depth, SAH, tree hash
    row = r"(\S+)\s+(\S+)\s+(\d+)\s+([\d.]+)\s+\d+\s+\d+\s+\d+\s+[\d.]+\s+([0-9a-f]{16})$"
    for l in open(path).read().splitlines():
        m = re.match(row, l)
        if m:
            scene, above, small, ms, h = m.groups()
            times.setdefault((scene, small, above), []).append(float(ms))
            hashes.setdefault((scene, small), set()).add(h)
    if not times:
        print("  missing: no rows in kd_par.txt")
    for (scene, small, above), ts in sorted(times.items()):
        print(
            f"- {scene}, small nodes {small}, chunks above {above}:"
            f" {min(ts):.1f}-{max(ts):.1f} ms ({len(ts)} builds)"
        )
    for (scene, small), h in sorted(hashes.items()):
        print(f"  - {scene}, small nodes {small}: {'one tree' if len(h) == 1 else 'TREES DIFFER: ' + ', '.join(sorted(h))}")


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    out = sys.argv[1]
    if not os.path.isdir(out):
        sys.exit(f"{out}: not a folder")
    mt = os.path.join(out, "machine.txt")
    if os.path.exists(mt):
        print("## Machine\n" + open(mt).read())
    builds(out)
    gpu_builder(out)
    kd_cost(out)
    cwbvh(out)
    cpu_ab(out)
    kd_par(out)


if __name__ == "__main__":
    main()
