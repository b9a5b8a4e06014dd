#!/usr/bin/env bash
# Point-to-surface distance at paper scale: `osteon distance` vs Open3D 0.16's
# RaycastingScene.compute_distance, same files, same run, same machine.
#
#   bench/distance_vs_open3d.sh [BUILD_DIR]     (default BUILD_DIR: build-bench beside this folder)
#
# What it does (deterministic: same files every run):
#  1. Builds `osteon` and `osteon_distance_bench_data` (Release, -DOSTEON_BUILD_BENCHMARKS=ON).
#  2. Generates, in a temporary folder deleted at exit (about 0.9 GB):
#     - a closed bone-like surface of 3.8M triangles: fixtures/bones/tibia_L_VHF.ply (59456
#       triangles) Loop-subdivided 3 times (OpenMesh), binary PLY;
#     - synthetic scans of it, area-uniform, 35 micron Gaussian noise along the normal, 0.5%
#       outliers 1-10 mm off, binary float32 PLY with normals: 1M, 6.7M and 20M points.
#  3. For each scan size, times the whole `osteon distance SCAN MESH --json` process (load,
#     index build with the edge analysis, queries, statistics; per-phase times from its JSON)
#     and an Open3D script doing the same job (load mesh and scan, RaycastingScene.add_triangles,
#     compute_distance, which builds the BVH on first use, and the same statistics with numpy),
#     each under /usr/bin/time -v for wall time and peak memory. Files are read once before,
#     so both start from the page cache.
#  4. Checks that the two agree on a 200k-point scan: ours is exact in double, Open3D's is float
#     (about 1e-4 mm at these coordinates, 100-1000 mm from the origin).
# Environment: REPEATS (default 1) runs per tool and size, best wall time kept; SIZES (default
# "1000000 6700000 20000000").
# Open3D is run with /usr/bin/python3 on purpose: a `python3` earlier on PATH may have no open3d.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$root/build-bench}"
repeats="${REPEATS:-1}"
sizes="${SIZES:-1000000 6700000 20000000}"
python=/usr/bin/python3

source "$root/bench/lib.sh"
build_targets "$build" osteon osteon_distance_bench_data
osteon="$build/app/osteon"
generate="$build/bench/osteon_distance_bench_data"
require_open3d

work="$(mktemp -d "${TMPDIR:-/tmp}/osteon_distance_vs_open3d.XXXXXX")"
trap 'rm -rf "$work"' EXIT
mesh="$work/tibia_loop3.ply"

cat >"$work/open3d_distance.py" <<'PY'
# The same job as `osteon distance SCAN MESH --json`, with Open3D; prints one JSON object.
import json, sys, time
start = time.perf_counter()
import numpy as np
import open3d as o3d
imports = time.perf_counter() - start
mesh_path, scan_path = sys.argv[1], sys.argv[2]
save = sys.argv[3] if len(sys.argv) > 3 else None
t = time.perf_counter()
legacy = o3d.io.read_triangle_mesh(mesh_path)
mesh = o3d.t.geometry.TriangleMesh.from_legacy(legacy, vertex_dtype=o3d.core.float32)
load_mesh = time.perf_counter() - t
t = time.perf_counter()
points = o3d.t.io.read_point_cloud(scan_path).point.positions
if points.dtype != o3d.core.float32:
    points = points.to(o3d.core.float32)
load_scan = time.perf_counter() - t
t = time.perf_counter()
scene = o3d.t.geometry.RaycastingScene()
scene.add_triangles(mesh)
distance = scene.compute_distance(points).numpy()  # builds the BVH on first use
query = time.perf_counter() - t
t = time.perf_counter()
d = distance.astype(np.float64)
stats = {"count": int(d.size), "mean_mm": float(d.mean()), "rms_mm": float(np.sqrt(np.mean(d * d))),
         "sd_mm": float(d.std()), "median_mm": float(np.quantile(d, 0.5, method="hazen")),
         "p95_mm": float(np.quantile(d, 0.95, method="hazen")), "p99_mm": float(np.quantile(d, 0.99, method="hazen")),
         "max_mm": float(d.max())}
statistics = time.perf_counter() - t
if save:
    np.save(save, distance)
print(json.dumps({"open3d": o3d.__version__, "points": int(points.shape[0]), "triangles": int(mesh.triangle.indices.shape[0]),
                  "timings_s": {"import": imports,
                                "load_mesh": load_mesh, "load_scan": load_scan, "build_and_query": query,
                                "statistics": statistics, "total": time.perf_counter() - start},
                  **stats}))
PY

# /usr/bin/time -v: "Elapsed (wall clock) time (h:mm:ss or m:ss): 0:21.53" and
# "Maximum resident set size (kbytes): 123456".
wall_s() { awk -F': ' '/Elapsed \(wall clock\)/ {n = split($2, p, ":"); s = 0; for (i = 1; i <= n; i++) s = s * 60 + p[i]; print s}' "$1"; }
peak_mb() { awk -F': ' '/Maximum resident set size/ {printf "%.0f", $2 / 1024}' "$1"; }
json() { "$python" -c "import json,sys; j=json.load(open(sys.argv[1])); print(eval(sys.argv[2], {}, {'j': j}))" "$1" "$2"; }

echo "generating the mesh (Loop subdivision of tibia_L_VHF.ply, 3 levels)..." >&2
"$generate" mesh "$root/fixtures/bones/tibia_L_VHF.ply" 3 "$mesh" >&2

declare -A o_wall o_peak o_query o_build o_total o3_wall o3_peak o3_query o3_total o_load o3_load o_stats o3_stats o_mean o3_mean
for n in $sizes; do
  scan="$work/scan_$n.ply"
  echo "generating a scan of $n points..." >&2
  "$generate" scan "$mesh" "$n" 1 "$scan" >&2
  cat "$scan" "$mesh" >/dev/null
  best=""
  for ((r = 0; r < repeats; r++)); do
    /usr/bin/time -v -o "$work/time.txt" "$osteon" distance "$scan" "$mesh" --json >"$work/ours_try.json"
    w="$(wall_s "$work/time.txt")"
    if [[ -z "$best" ]] || awk -v a="$w" -v b="$best" 'BEGIN {exit !(a < b)}'; then
      best="$w"; cp "$work/ours_try.json" "$work/ours_$n.json"; cp "$work/time.txt" "$work/ours_time_$n.txt"
    fi
  done
  o_wall[$n]="$best"; o_peak[$n]="$(peak_mb "$work/ours_time_$n.txt")"
  o_query[$n]="$(json "$work/ours_$n.json" "j['timings_s']['query']")"
  o_build[$n]="$(json "$work/ours_$n.json" "j['timings_s']['build_index']")"
  o_load[$n]="$(json "$work/ours_$n.json" "j['timings_s']['load_scan'] + j['timings_s']['load_mesh']")"
  o_stats[$n]="$(json "$work/ours_$n.json" "j['timings_s']['statistics']")"
  o_total[$n]="$(json "$work/ours_$n.json" "j['timings_s']['total']")"
  o_mean[$n]="$(json "$work/ours_$n.json" "j['mean_mm']")"
  best=""
  for ((r = 0; r < repeats; r++)); do
    /usr/bin/time -v -o "$work/time.txt" "$python" "$work/open3d_distance.py" "$mesh" "$scan" >"$work/o3d_try.json"
    w="$(wall_s "$work/time.txt")"
    if [[ -z "$best" ]] || awk -v a="$w" -v b="$best" 'BEGIN {exit !(a < b)}'; then
      best="$w"; cp "$work/o3d_try.json" "$work/o3d_$n.json"; cp "$work/time.txt" "$work/o3d_time_$n.txt"
    fi
  done
  o3_wall[$n]="$best"; o3_peak[$n]="$(peak_mb "$work/o3d_time_$n.txt")"
  o3_query[$n]="$(json "$work/o3d_$n.json" "j['timings_s']['build_and_query']")"
  o3_load[$n]="$(json "$work/o3d_$n.json" "j['timings_s']['load_mesh'] + j['timings_s']['load_scan']")"
  o3_stats[$n]="$(json "$work/o3d_$n.json" "j['timings_s']['statistics']")"
  o3_total[$n]="$(json "$work/o3d_$n.json" "j['timings_s']['total']")"
  o3_mean[$n]="$(json "$work/o3d_$n.json" "j['mean_mm']")"
  rm -f "$scan"
done

echo "checking agreement on 200000 points..." >&2
sub="$work/scan_sub.ply"
"$generate" scan "$mesh" 200000 7 "$sub" >&2
"$osteon" distance "$sub" "$mesh" --out "$work/sub_ours.ply" >/dev/null
"$python" "$work/open3d_distance.py" "$mesh" "$sub" "$work/sub_o3d.npy" >/dev/null
agreement="$("$python" - "$work/sub_ours.ply" "$work/sub_o3d.npy" <<'PY'
import sys
import numpy as np
path = sys.argv[1]
with open(path, "rb") as f:
    names, n = [], 0
    while True:
        line = f.readline().decode().strip()
        if line.startswith("element vertex"): n = int(line.split()[2])
        elif line.startswith("property double"): names.append((line.split()[2], "<f8"))
        elif line.startswith("property float"): names.append((line.split()[2], "<f4"))  # x, y, z of a float scan
        elif line.startswith("property"): sys.exit("unexpected property type: " + line)
        elif line == "end_header": break
    data = np.fromfile(f, dtype=np.dtype(names), count=n)
ours, theirs = data["distance"], np.load(sys.argv[2]).astype(np.float64)
diff = np.abs(ours - theirs)
print(f"{diff.max():.3e} {np.quantile(diff, 0.99):.3e} {np.median(diff):.3e} {n}")
PY
)"
read -r diff_max diff_p99 diff_median n_sub <<<"$agreement"

main=6700000
[[ -n "${o_wall[$main]:-}" ]] || main="$(echo $sizes | awk '{print $NF}')"
faces="$(json "$work/ours_$main.json" "j['mesh']['faces']")"
cores="$(nproc)"
echo
echo "Point-to-surface distance, $main points to $faces triangles (Loop-subdivided tibia), $cores cores"
echo "command: $0 $*   (REPEATS=$repeats, SIZES=\"$sizes\")"
printf '%-34s %12s %12s %8s\n' "" "osteon" "Open3D 0.16" "ratio"
ratio() { awk -v a="$1" -v b="$2" 'BEGIN {printf "%.1fx", b / a}'; }
printf '%-34s %12.2f %12.2f\n' "load mesh + scan [s]" "${o_load[$main]}" "${o3_load[$main]}"
printf '%-34s %12.2f %12s\n' "build index + edge analysis [s]" "${o_build[$main]}" "(in query)"
printf '%-34s %12.2f %12.2f %8s\n' "query [s] (Open3D: build + query)" "${o_query[$main]}" "${o3_query[$main]}" \
  "$(ratio "$(awk -v a="${o_query[$main]}" -v b="${o_build[$main]}" 'BEGIN {print a + b}')" "${o3_query[$main]}")"
printf '%-34s %12.2f %12.2f\n' "statistics [s]" "${o_stats[$main]}" "${o3_stats[$main]}"
printf '%-34s %12.2f %12.2f %8s\n' "job total, in-process [s]" "${o_total[$main]}" "${o3_total[$main]}" \
  "$(ratio "${o_total[$main]}" "${o3_total[$main]}")"
printf '%-34s %12.2f %12.2f %8s\n' "process wall time [s]" "${o_wall[$main]}" "${o3_wall[$main]}" \
  "$(ratio "${o_wall[$main]}" "${o3_wall[$main]}")"
printf '%-34s %12s %12s\n' "peak memory [MB]" "${o_peak[$main]}" "${o3_peak[$main]}"
printf '%-34s %12.6f %12.6f\n' "mean distance [mm]" "${o_mean[$main]}" "${o3_mean[$main]}"
echo
echo "Scaling (process wall time; query time in brackets; Open3D's includes its BVH build)"
printf '%-12s %22s %22s %8s %12s %12s\n' "points" "osteon [s]" "Open3D [s]" "ratio" "osteon MB" "Open3D MB"
for n in $sizes; do
  printf '%-12s %10.2f (%8.2f) %10.2f (%8.2f) %8s %12s %12s\n' "$n" "${o_wall[$n]}" "${o_query[$n]}" \
    "${o3_wall[$n]}" "${o3_query[$n]}" "$(ratio "${o_wall[$n]}" "${o3_wall[$n]}")" "${o_peak[$n]}" "${o3_peak[$n]}"
done
echo
echo "Agreement on $n_sub points: |osteon - Open3D| max $diff_max mm, P99 $diff_p99 mm, median $diff_median mm"
