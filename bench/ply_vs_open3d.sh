#!/usr/bin/env bash
# PLY read speed, osteon vs Open3D, on one generated 6.7M-point binary PLY with normals (160 MB).
#
#   bench/ply_vs_open3d.sh [BUILD_DIR]      (default BUILD_DIR: build-bench beside this folder)
#
# Builds the timer if needed (Release, -DOSTEON_BUILD_BENCHMARKS=ON), generates the file once
# into a temporary folder, reads it once to put it in the page cache, then times, in this one
# run and on this one file, best of $REPEATS (default 5):
#   osteon::read_point_cloud(path), osteon::read_geometry(path), osteon parsing the bytes
#   already in memory, open3d.io.read_point_cloud(path) (Debian python3-open3d), and `cat`
#   of the file to /dev/null (the page-cache bandwidth bound).
# Open3D is run with /usr/bin/python3 on purpose: a `python3` earlier on PATH (pyenv) has no open3d.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$root/build-bench}"
repeats="${REPEATS:-5}"
python=/usr/bin/python3
timer="$build/bench/osteon_ply_read_timer"

source "$root/bench/lib.sh"
build_targets "$build" osteon_ply_read_timer
require_open3d

work="$(mktemp -d "${TMPDIR:-/tmp}/osteon_ply_vs_open3d.XXXXXX")"
trap 'rm -rf "$work"' EXIT
file="$work/scan_6.7M.ply"
"$timer" generate "$file"
cat "$file" >/dev/null

read -r osteon_cloud_s osteon_geometry_s osteon_parse_s n_points <<<"$("$timer" read "$file" "$repeats")"

open3d_s="$("$python" - "$file" "$repeats" "$n_points" <<'PY'
import sys, time
import open3d as o3d
path, repeats, expected = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
best = float("inf")
for _ in range(repeats):
    start = time.perf_counter()
    cloud = o3d.io.read_point_cloud(path)
    best = min(best, time.perf_counter() - start)
    if len(cloud.points) != expected or not cloud.has_normals():
        sys.exit(f"open3d read {len(cloud.points)} points (normals: {cloud.has_normals()}), expected {expected}")
print(f"{best:.6f}")
PY
)"

cat_s="$("$python" - "$file" "$repeats" <<'PY'
import subprocess, sys, time
best = float("inf")
for _ in range(int(sys.argv[2])):
    start = time.perf_counter()
    subprocess.run(["cat", sys.argv[1]], stdout=subprocess.DEVNULL, check=True)
    best = min(best, time.perf_counter() - start)
print(f"{best:.6f}")
PY
)"

size_mb="$(( $(stat -c %s "$file") / 1000000 ))"
echo "PLY read: $n_points points, float x y z nx ny nz, binary little endian, ${size_mb} MB; best of $repeats"
echo "machine: $(nproc) cores, $(uname -sr); load average $(cut -d' ' -f1-3 /proc/loadavg)"
awk -v o3d="$open3d_s" -v cloud="$osteon_cloud_s" -v geom="$osteon_geometry_s" -v parse="$osteon_parse_s" \
    -v cat_s="$cat_s" 'BEGIN {
  printf "%-44s %10s %14s\n", "reader", "time (s)", "Open3D / this"
  printf "%-44s %10.3f %14.1f\n", "open3d.io.read_point_cloud", o3d, 1.0
  printf "%-44s %10.3f %14.1f\n", "osteon::read_point_cloud", cloud, o3d / cloud
  printf "%-44s %10.3f %14.1f\n", "osteon::read_geometry", geom, o3d / geom
  printf "%-44s %10.3f %14.1f\n", "osteon parse only (bytes already in memory)", parse, o3d / parse
  printf "%-44s %10.3f %14.1f\n", "cat FILE > /dev/null (page cache bound)", cat_s, o3d / cat_s
}'
