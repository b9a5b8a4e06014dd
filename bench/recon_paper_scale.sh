#!/usr/bin/env bash
# The whole `osteon recon` at paper scale (two passes, about 6.7 million raw points, a tibia),
# with every stage's time, peak memory, pose and surface accuracy against the known truth, and
# Open3D 0.16's screened Poisson on the same cleaned cloud at the same depth, in the same run.
#
#   bench/recon_paper_scale.sh [BUILD_DIR]     (default BUILD_DIR: build-bench beside this folder)
#
# What it does (deterministic: same files every run):
#  1. Builds `osteon` (Release, -DOSTEON_BUILD_BENCHMARKS=ON).
#  2. In a temporary folder deleted at exit (about 2 GB): `osteon scan-sim` of
#     fixtures/bones/tibia_L_VHF.ply (seed 1, two passes turned 180 degrees, SPACING mm rays,
#     35 micron noise, 0.1% outliers, slab and plasticine), with four landmarks (the mesh's
#     extreme vertices along -z, +z, -x, +y, as the demo sample) carried into each pass frame.
#  3. `osteon recon` on the two raw passes with their landmarks, Poisson depth DEPTH and the
#     levels of detail LODS, under /usr/bin/time -v (wall time, peak memory); the per-stage
#     times come from its recon.json.
#  4. Open3D's create_from_point_cloud_poisson (n_threads=-1) on recon's cleaned, aligned and
#     filtered cloud (cloud.ply, the exact Poisson input), same depth, under /usr/bin/time -v.
#  5. Accuracy: pass 2's pose against the truth (rotation and translation error); both Poisson
#     meshes and every level moved into the mesh frame with pass 1's true pose, then
#     `osteon distance` from every vertex to the true mesh: mean, P99, max.
# Environment: SPACING (default 0.27 mm: about 6.7M raw points in all), DEPTH (default 10),
# LODS (default "0.5:0.05 1:0.1 2:0.2").
# Open3D is run with /usr/bin/python3 on purpose: a `python3` earlier on PATH may have no open3d.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$root/build-bench}"
spacing="${SPACING:-0.27}"
depth="${DEPTH:-10}"
lods="${LODS:-0.5:0.05 1:0.1 2:0.2}"
python=/usr/bin/python3

source "$root/bench/lib.sh"
build_targets "$build" osteon
osteon="$build/app/osteon"
require_open3d

work="$(mktemp -d "${TMPDIR:-/tmp}/osteon_recon_paper_scale.XXXXXX")"
trap 'rm -rf "$work"' EXIT
bone="$root/fixtures/bones/tibia_L_VHF.ply"

# Landmarks, pose errors and distance statistics against the truth: bench/recon_truth.py (shared
# with small_bone_poses.sh).
truth="$root/bench/recon_truth.py"

cat >"$work/open3d_poisson.py" <<'PY'
# Open3D's screened Poisson on one cloud with normals; prints one JSON object.
import json, sys, time
start = time.perf_counter()
import numpy as np
import open3d as o3d
sys.path.insert(0, sys.argv[1])
from recon_truth import read_vertices
depth, out, cloud = int(sys.argv[2]), sys.argv[3], sys.argv[4]
t = time.perf_counter()
v = read_vertices(cloud)
pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.stack([v["x"], v["y"], v["z"]], 1).astype(np.float64)))
pcd.normals = o3d.utility.Vector3dVector(np.stack([v["nx"], v["ny"], v["nz"]], 1).astype(np.float64))
load = time.perf_counter() - t
t = time.perf_counter()
mesh, density = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(pcd, depth=depth)
solve = time.perf_counter() - t
mesh.vertex_normals = o3d.utility.Vector3dVector()
o3d.io.write_triangle_mesh(out, mesh, write_ascii=False)
print(json.dumps({"points": len(pcd.points), "vertices": len(mesh.vertices), "faces": len(mesh.triangles),
                  "timings_s": {"load": load, "solve": solve, "total": time.perf_counter() - start}}))
PY

wall_s() { awk -F': ' '/Elapsed \(wall clock\)/ {n = split($2, p, ":"); s = 0; for (i = 1; i <= n; i++) s = s * 60 + p[i]; print s}' "$1"; }
peak_mb() { awk -F': ' '/Maximum resident set size/ {printf "%.0f", $2 / 1024}' "$1"; }
json() { "$python" -c "import json,sys; j=json.load(open(sys.argv[1])); print(eval(sys.argv[2], {}, {'j': j}))" "$1" "$2"; }

echo "simulating two scan passes of the tibia at $spacing mm..." >&2
"$python" "$truth" landmarks "$bone" >"$work/mesh_landmarks.csv"
"$osteon" scan-sim "$bone" --out "$work/sim" --passes 2 --spacing-mm "$spacing" --seed 1 \
  --landmarks "$work/mesh_landmarks.csv" >"$work/sim.txt"
"$python" "$truth" pass-landmarks "$work/sim/truth.json" "$work/sim"
raw_points="$(json "$work/sim/truth.json" "sum(p['points'] for p in j['passes'])")"
bone_points="$(json "$work/sim/truth.json" "sum(p['points_by_label']['bone'] for p in j['passes'])")"
cat "$work/sim/pass1.ply" "$work/sim/pass2.ply" >/dev/null

lod_flags=()
for l in $lods; do lod_flags+=(--lod "$l"); done
echo "osteon recon (depth $depth, levels $lods)..." >&2
/usr/bin/time -v -o "$work/recon.time" "$osteon" recon --scan "$work/sim/pass1.ply" --scan "$work/sim/pass2.ply" \
  --landmarks "$work/sim/pass1_landmarks.csv" --landmarks "$work/sim/pass2_landmarks.csv" \
  --depth "$depth" "${lod_flags[@]}" --out "$work/recon" --json --quiet >"$work/recon.json"
echo "Open3D create_from_point_cloud_poisson on the same cloud..." >&2
/usr/bin/time -v -o "$work/o3d.time" "$python" "$work/open3d_poisson.py" "$root/bench" "$depth" "$work/o3d.ply" \
  "$work/recon/cloud.ply" >"$work/o3d.json"

echo "accuracy against the true surface..." >&2
"$python" "$truth" pose-error "$work/sim/truth.json" "$work/recon/poses.json" "$bone" >"$work/pose.json"
meshes=(poisson)
for l in $lods; do
  e="${l%%:*}"; d="${l##*:}"
  meshes+=("$(printf 'lod_%.3f_%.3f' "$e" "$d")")
done
to_mesh="$work/sim/truth.json#/passes/0/mesh_from_pass"
for m in "${meshes[@]}"; do
  "$osteon" convert "$work/recon/$m.ply" "$work/$m.mesh.ply" --transform "$to_mesh" >/dev/null
  "$osteon" distance "$work/$m.mesh.ply" "$bone" --out "$work/$m.d.ply" >/dev/null
  "$python" "$truth" distance-stats "$work/$m.d.ply" >"$work/$m.stats.json"
done
"$osteon" convert "$work/o3d.ply" "$work/o3d.mesh.ply" --transform "$to_mesh" >/dev/null
"$osteon" distance "$work/o3d.mesh.ply" "$bone" --out "$work/o3d.d.ply" >/dev/null
"$python" "$truth" distance-stats "$work/o3d.d.ply" >"$work/o3d.stats.json"

echo
echo "osteon recon at paper scale: $raw_points raw points in 2 passes ($bone_points bone), spacing $spacing mm, depth $depth, $(nproc) cores"
echo "command: $0 $*   (SPACING=$spacing, DEPTH=$depth, LODS=\"$lods\")"
echo
printf '%-28s %10s\n' "stage" "time [s]"
"$python" - "$work/recon.json" <<'PY'
import json, sys
for stage, s in json.load(open(sys.argv[1]))["timings_s"].items():
    print("%-28s %10.2f" % (stage, s))
PY
printf '%-28s %10.2f\n' "process wall time" "$(wall_s "$work/recon.time")"
printf '%-28s %10s\n' "peak memory [MB]" "$(peak_mb "$work/recon.time")"
echo
printf 'pass 2 pose vs truth: rotation %.5f deg, translation %.4f mm, largest bone-vertex displacement %.4f mm\n' \
  "$(json "$work/pose.json" "j['rotation_error_deg']")" "$(json "$work/pose.json" "j['translation_error_mm']")" \
  "$(json "$work/pose.json" "j['max_vertex_displacement_mm']")"
echo
printf '%-28s %10s %10s %10s %10s %10s %10s\n' "surface" "triangles" "mean mm" "P99 mm" "max mm" "time s" "peak MB"
for m in "${meshes[@]}"; do
  printf '%-28s %10s %10.4f %10.4f %10.4f\n' "osteon $m" "$(json "$work/recon.json" "j['stages']['poisson']['faces'] if '$m' == 'poisson' else [l['faces'] for l in j['stages']['levels'] if 'lod_%.3f_%.3f' % (l['edge_length_mm'], l['distance_mm']) == '$m'][0]")" \
    "$(json "$work/$m.stats.json" "j['mean_mm']")" "$(json "$work/$m.stats.json" "j['p99_mm']")" "$(json "$work/$m.stats.json" "j['max_mm']")"
done
printf '%-28s %10s %10.4f %10.4f %10.4f %10.2f %10s\n' "Open3D 0.16 Poisson" "$(json "$work/o3d.json" "j['faces']")" \
  "$(json "$work/o3d.stats.json" "j['mean_mm']")" "$(json "$work/o3d.stats.json" "j['p99_mm']")" \
  "$(json "$work/o3d.stats.json" "j['max_mm']")" "$(wall_s "$work/o3d.time")" "$(peak_mb "$work/o3d.time")"
echo "(osteon's Poisson time is the 'poisson' stage above; Open3D's is its whole process, load and write included)"
