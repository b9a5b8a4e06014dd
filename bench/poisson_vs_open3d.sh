#!/usr/bin/env bash
# Screened Poisson at bone-scan scale: `osteon poisson` vs Open3D 0.16's Python
# create_from_point_cloud_poisson, same cloud, same depth, same run, same machine, and the accuracy
# of both against the true bone surface.
#
#   bench/poisson_vs_open3d.sh [BUILD_DIR]     (default BUILD_DIR: build-bench beside this folder)
#
# What it does (deterministic: same files every run):
#  1. Builds `osteon` (Release, -DOSTEON_BUILD_BENCHMARKS=ON).
#  2. In a temporary folder deleted at exit (about 0.3 GB): `osteon scan-sim` of
#     fixtures/bones/tibia_L_VHF.ply (seed 1, two passes turned 180 degrees, $SPACING mm spacing,
#     35 micron noise, 0.1% outliers, slab and plasticine; about 1.15M bone points), each pass
#     cleaned by `osteon clean` and moved into the mesh frame with its true pose
#     (convert --transform truth.json#/passes/N/mesh_from_pass, as scripts/demo does).
#  3. Times, each under /usr/bin/time -v (wall time, peak memory), on the two cleaned passes:
#     - `osteon poisson` (deterministic: the solver on one thread; support labelling on all);
#     - `osteon poisson --nondeterministic` (the solver on every core, as Open3D's default);
#     - Open3D's create_from_point_cloud_poisson (n_threads=-1: every core) on the same points
#       and normals (read with numpy from the same PLY files), mesh written to PLY.
#  4. Accuracy: `osteon distance` from every vertex of each mesh to the true mesh; mean, P99 and
#     max over all vertices, and for osteon also over its supported vertices (unsupported = 0).
# Environment: DEPTH (default 10), REPEATS (default 1) runs per tool, best wall time kept,
# SPACING (default 0.5) the scanner's ray spacing in mm (`scan-sim --spacing-mm`): 0.27 gives
# about 6.6M raw points, 3.9M after cleaning, the paper-scale case of bench/recon_paper_scale.sh.
# Open3D is run with /usr/bin/python3 on purpose: a `python3` earlier on PATH may have no open3d.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$root/build-bench}"
depth="${DEPTH:-10}"
repeats="${REPEATS:-1}"
spacing="${SPACING:-0.5}"
python=/usr/bin/python3

source "$root/bench/lib.sh"
build_targets "$build" osteon
osteon="$build/app/osteon"
require_open3d

work="$(mktemp -d "${TMPDIR:-/tmp}/osteon_poisson_vs_open3d.XXXXXX")"
trap 'rm -rf "$work"' EXIT
bone="$root/fixtures/bones/tibia_L_VHF.ply"

# The PLY vertex reader (our files and Open3D's) is bench/recon_truth.py's; the scripts below
# import it as `ply` from the work folder.
printf 'import sys\nsys.path.insert(0, %s)\nfrom recon_truth import read_vertices\n' "'$root/bench'" >"$work/ply.py"

cat >"$work/open3d_poisson.py" <<'PY'
# Open3D's screened Poisson on the concatenated clouds; prints one JSON object.
import json, sys, time
start = time.perf_counter()
import numpy as np
import open3d as o3d
sys.path.insert(0, sys.argv[1])
from ply import read_vertices
depth, out = int(sys.argv[2]), sys.argv[3]
t = time.perf_counter()
parts = [read_vertices(p) for p in sys.argv[4:]]
P = np.concatenate([np.stack([v["x"], v["y"], v["z"]], 1).astype(np.float64) for v in parts])
N = np.concatenate([np.stack([v["nx"], v["ny"], v["nz"]], 1).astype(np.float64) for v in parts])
pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(P))
pcd.normals = o3d.utility.Vector3dVector(N)
load = time.perf_counter() - t
t = time.perf_counter()
mesh, density = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(pcd, depth=depth)
solve = time.perf_counter() - t
t = time.perf_counter()
mesh.vertex_normals = o3d.utility.Vector3dVector()
o3d.io.write_triangle_mesh(out, mesh, write_ascii=False)
write = time.perf_counter() - t
print(json.dumps({"open3d": o3d.__version__, "points": int(P.shape[0]), "vertices": len(mesh.vertices),
                  "faces": len(mesh.triangles), "edge_manifold": mesh.is_edge_manifold(allow_boundary_edges=False),
                  "vertex_manifold": mesh.is_vertex_manifold(),
                  "timings_s": {"load": load, "solve": solve, "write": write,
                                "total": time.perf_counter() - start}}))
PY

cat >"$work/stats.py" <<'PY'
# Distance statistics of the mesh vertices (osteon distance --out), optionally over the supported ones.
import json, sys
import numpy as np
sys.path.insert(0, sys.argv[1])
from ply import read_vertices
d = read_vertices(sys.argv[2])["distance"].astype(np.float64)
def stats(x):
    return {"count": int(x.size), "mean_mm": float(x.mean()), "p99_mm": float(np.quantile(x, 0.99, method="hazen")),
            "max_mm": float(x.max())}
out = {"all": stats(d)}
if len(sys.argv) > 3:
    supported = read_vertices(sys.argv[3])["unsupported"] == 0
    out["supported"] = stats(d[supported])
    out["supported_share"] = float(supported.mean())
print(json.dumps(out))
PY

wall_s() { awk -F': ' '/Elapsed \(wall clock\)/ {n = split($2, p, ":"); s = 0; for (i = 1; i <= n; i++) s = s * 60 + p[i]; print s}' "$1"; }
peak_mb() { awk -F': ' '/Maximum resident set size/ {printf "%.0f", $2 / 1024}' "$1"; }
json() { "$python" -c "import json,sys; j=json.load(open(sys.argv[1])); print(eval(sys.argv[2], {}, {'j': j}))" "$1" "$2"; }

echo "simulating two scan passes of the tibia..." >&2
"$osteon" scan-sim "$bone" --out "$work/scan" --seed 1 --spacing-mm "$spacing" >&2
clouds=()
for i in 1 2; do
  "$osteon" clean "$work/scan/pass$i.ply" --out "$work/pass${i}_clean.ply" >/dev/null
  "$osteon" convert "$work/pass${i}_clean.ply" "$work/pass${i}_mesh.ply" \
    --transform "$work/scan/truth.json#/passes/$((i - 1))/mesh_from_pass" >/dev/null
  clouds+=("$work/pass${i}_mesh.ply")
done
cat "${clouds[@]}" >/dev/null

# run NAME COMMAND...: best of $repeats wall times; keeps NAME.json (stdout) and NAME.time.
run() {
  local name="$1" best="" w
  shift
  for ((r = 0; r < repeats; r++)); do
    /usr/bin/time -v -o "$work/time.txt" "$@" >"$work/try.json"
    w="$(wall_s "$work/time.txt")"
    if [[ -z "$best" ]] || awk -v a="$w" -v b="$best" 'BEGIN {exit !(a < b)}'; then
      best="$w"; cp "$work/try.json" "$work/$name.json"; cp "$work/time.txt" "$work/$name.time"
    fi
  done
}
echo "osteon poisson (deterministic)..." >&2
run ours "$osteon" poisson "${clouds[@]}" --depth "$depth" --out "$work/ours.ply" --json
echo "osteon poisson --nondeterministic..." >&2
run ours_mt "$osteon" poisson "${clouds[@]}" --depth "$depth" --nondeterministic --out "$work/ours_mt.ply" --json
echo "Open3D create_from_point_cloud_poisson..." >&2
run o3d "$python" "$work/open3d_poisson.py" "$work" "$depth" "$work/o3d.ply" "${clouds[@]}"

echo "distances to the true surface..." >&2
for name in ours ours_mt o3d; do
  "$osteon" distance "$work/$name.ply" "$bone" --out "$work/${name}_d.ply" >/dev/null
done
"$python" "$work/stats.py" "$work" "$work/ours_d.ply" "$work/ours.ply" >"$work/ours_stats.json"
"$python" "$work/stats.py" "$work" "$work/ours_mt_d.ply" "$work/ours_mt.ply" >"$work/ours_mt_stats.json"
"$python" "$work/stats.py" "$work" "$work/o3d_d.ply" >"$work/o3d_stats.json"

points="$(json "$work/ours.json" "j['points']")"
cores="$(nproc)"
echo
echo "Screened Poisson, depth $depth, $points points (two cleaned virtual-scanner passes of the tibia, mesh frame), $cores cores"
echo "command: $0 $*   (DEPTH=$depth, REPEATS=$repeats, SPACING=$spacing)"
printf '%-34s %14s %14s %14s\n' "" "osteon" "osteon --nondet" "Open3D 0.16"
printf '%-34s %14s %14s %14s\n' "solver threads" "$(json "$work/ours.json" "j['engine']['threads']")" \
  "$(json "$work/ours_mt.json" "j['engine']['threads']")" "$cores"
printf '%-34s %14.2f %14.2f %14.2f\n' "load [s]" "$(json "$work/ours.json" "j['timings_s']['load']")" \
  "$(json "$work/ours_mt.json" "j['timings_s']['load']")" "$(json "$work/o3d.json" "j['timings_s']['load']")"
printf '%-34s %14.2f %14.2f %14.2f\n' "Poisson solve + extraction [s]" "$(json "$work/ours.json" "j['timings_s']['solve']")" \
  "$(json "$work/ours_mt.json" "j['timings_s']['solve']")" "$(json "$work/o3d.json" "j['timings_s']['solve']")"
printf '%-34s %14.2f %14.2f %14s\n' "checks + support labelling [s]" \
  "$(json "$work/ours.json" "j['timings_s']['poisson'] - j['timings_s']['solve']")" \
  "$(json "$work/ours_mt.json" "j['timings_s']['poisson'] - j['timings_s']['solve']")" "-"
printf '%-34s %14.2f %14.2f %14.2f\n' "process wall time [s]" "$(wall_s "$work/ours.time")" \
  "$(wall_s "$work/ours_mt.time")" "$(wall_s "$work/o3d.time")"
printf '%-34s %14s %14s %14s\n' "peak memory [MB]" "$(peak_mb "$work/ours.time")" "$(peak_mb "$work/ours_mt.time")" \
  "$(peak_mb "$work/o3d.time")"
printf '%-34s %14s %14s %14s\n' "vertices" "$(json "$work/ours.json" "j['mesh']['vertices']")" \
  "$(json "$work/ours_mt.json" "j['mesh']['vertices']")" "$(json "$work/o3d.json" "j['vertices']")"
printf '%-34s %14s %14s %14s\n' "closed and manifold" "$(json "$work/ours.json" "j['mesh']['topology']['closed'] and j['mesh']['topology']['manifold']")" \
  "$(json "$work/ours_mt.json" "j['mesh']['topology']['closed'] and j['mesh']['topology']['manifold']")" \
  "$(json "$work/o3d.json" "j['edge_manifold'] and j['vertex_manifold']")"
for key in mean_mm p99_mm max_mm; do
  printf '%-34s %14.4f %14.4f %14.4f\n' "error, all vertices, ${key%_mm} [mm]" "$(json "$work/ours_stats.json" "j['all']['$key']")" \
    "$(json "$work/ours_mt_stats.json" "j['all']['$key']")" "$(json "$work/o3d_stats.json" "j['all']['$key']")"
done
for key in mean_mm p99_mm max_mm; do
  printf '%-34s %14.4f %14.4f %14s\n' "error, supported, ${key%_mm} [mm]" "$(json "$work/ours_stats.json" "j['supported']['$key']")" \
    "$(json "$work/ours_mt_stats.json" "j['supported']['$key']")" "-"
done
printf '%-34s %14.4f %14.4f %14s\n' "unsupported area share" "$(json "$work/ours.json" "j['support']['unsupported_area_share']")" \
  "$(json "$work/ours_mt.json" "j['support']['unsupported_area_share']")" "-"
printf '%-34s %14.4f %14.4f %14s\n' "unsupported distance [mm]" "$(json "$work/ours.json" "j['support']['unsupported_distance_mm']")" \
  "$(json "$work/ours_mt.json" "j['support']['unsupported_distance_mm']")" "-"
