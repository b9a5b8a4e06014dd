#!/usr/bin/env bash
# Delaunay refinement remeshing (`osteon remesh`, CGAL Mesh_3) at the paper's three levels of
# detail, on the bundled tibia and on a dense, Poisson-like version of it.
#
#   bench/remesh_levels.sh [BUILD_DIR]     (default BUILD_DIR: build-bench beside this folder)
#
# What it does (deterministic: same files and outputs every run):
#  1. Builds `osteon` and `osteon_distance_bench_data` (Release, -DOSTEON_BUILD_BENCHMARKS=ON).
#  2. Inputs: fixtures/bones/tibia_L_VHF.ply (29 730 vertices, 59 456 triangles), and the same
#     tibia Loop-subdivided LEVELS times (OpenMesh; default 3: 1.9M vertices, 3.8M triangles, the
#     size of the paper's 1.75M-vertex Poisson mesh), written to a temporary folder deleted at exit.
#  3. For each input and each level (default "0.5:0.05 1:0.1 2:0.2"): `osteon remesh --json`
#     under /usr/bin/time -v (wall time and peak memory of the whole process: load, AABB tree,
#     refinement, checks, write), then `osteon deviation LEVEL INPUT --json` (Metro, both ways,
#     0.25 mm sampling): mean, max of both directions against the input surface.
#  4. Prints one table row per input and level.
# Environment: LODS (default "0.5:0.05 1:0.1 2:0.2"), LEVELS (Loop subdivisions of the dense
# input, default 3; 0 skips the dense input), KEEP=DIR keeps the remeshed files in DIR.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$root/build-bench}"
lods="${LODS:-0.5:0.05 1:0.1 2:0.2}"
levels="${LEVELS:-3}"
python=/usr/bin/python3

source "$root/bench/lib.sh"
build_targets "$build" osteon osteon_distance_bench_data
osteon="$build/app/osteon"
generate="$build/bench/osteon_distance_bench_data"

work="$(mktemp -d "${TMPDIR:-/tmp}/osteon_remesh_levels.XXXXXX")"
trap 'rm -rf "$work"' EXIT
inputs=("$root/fixtures/bones/tibia_L_VHF.ply")
if [[ "$levels" != 0 ]]; then
  "$generate" mesh "$root/fixtures/bones/tibia_L_VHF.ply" "$levels" "$work/tibia_loop$levels.ply" >&2
  inputs+=("$work/tibia_loop$levels.ply")
fi

printf '%-22s %-9s %9s %9s %9s %8s %9s %9s %9s %9s %9s\n' input lod in_verts verts tris ">=30deg" \
  "time_s" "peak_GB" "dev_mean" "dev_max" "circ_max"
for input in "${inputs[@]}"; do
  name="$(basename "$input" .ply)"
  for lod in $lods; do
    out="$work/$name"
    /usr/bin/time -v "$osteon" remesh "$input" --lod "$lod" --out-dir "$out" --json >"$work/remesh.json" \
      2>"$work/time.txt" || { cat "$work/time.txt" >&2; exit 1; }
    peak_kb="$(awk -F': ' '/Maximum resident set size/ {print $2}' "$work/time.txt")"
    wall="$(awk -F': ' '/Elapsed \(wall clock\)/ {print $2}' "$work/time.txt")"
    level_path="$("$python" -c 'import json,sys; print(json.load(open(sys.argv[1]))["levels"][0]["path"])' "$work/remesh.json")"
    "$osteon" deviation "$level_path" "$input" --json >"$work/deviation.json"
    "$python" - "$work/remesh.json" "$work/deviation.json" "$name" "$lod" "$wall" "$peak_kb" <<'PY'
import json, sys
r = json.load(open(sys.argv[1])); d = json.load(open(sys.argv[2]))
name, lod, wall, peak_kb = sys.argv[3:7]
in_verts = r["input"]["vertices"]
l = r["levels"][0]
m, s = wall.split(":")[-2:]
wall_s = 60 * float(m) + float(s)
if wall.count(":") == 2: wall_s += 3600 * float(wall.split(":")[0])
mean = d["both_ways"]["mean_mm"]
dmax = d["hausdorff"]["symmetric_mm"]
print(f'{name:22s} {lod:9s} {int(in_verts):9d} {l["vertices"]:9d} {l["triangles"]:9d} '
      f'{100 * l["share_angles_at_least_30"]:7.2f}% {wall_s:9.1f} {int(peak_kb) / 1e6:9.2f} '
      f'{mean:9.4f} {dmax:9.4f} {l["max_circumcentre_distance_mm"]:9.4f}')
PY
    if [[ -n "${KEEP:-}" ]]; then mkdir -p "$KEEP" && cp "$level_path" "$KEEP/${name}_$(basename "$level_path")"; fi
    rm -rf "$out"
  done
done
