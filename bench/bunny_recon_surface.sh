#!/usr/bin/env bash
# The second half of issue 4's real-scan check: the surface `osteon recon` makes from the ten raw
# Stanford bunny range scans, against the lab's own reconstruction bun_zipper.ply.
#
#   bench/bunny_recon_surface.sh [BUILD_DIR]     (default BUILD_DIR: build-bench beside this folder)
#
# What it does (deterministic: same numbers every run, timings aside):
#  1. bench/bunny_recon_poses.sh with the surface stages on: the same `osteon recon --unit m
#     --no-clean --seed 1 --align-reference best` on the ten scans, but with Poisson at depth
#     DEPTH (9: finest cell 1.1 x 155.9 mm / 2^9 = 0.33 mm, just under the scans' ~0.5 mm
#     sampling) and the levels LOD (default 1:0.1; on this surface the 0.1 mm distance, not the
#     edge, sets the size: 0.32 mm edges, 1.2 M triangles, most of the run's time; docs/recon.md);
#     prints its pose table, wall time, CPU time and peak memory.
#  2. bun_zipper.ply (metres, bun.conf's world frame: SOURCES.md) into our frame, bun000's, in mm:
#     p_bun000 = W_0^-1 p_world, W_0 bun000's bun.conf pose (bench/bunny_conf.py). bun000's entry
#     is t = 0, q = (0, 0, 0, 1), so W_0 is the identity and only the unit changes, but the step is
#     written out so that a conf with another first pose stays right. Our poses, not bun.conf's,
#     place our surface: the deviation includes our pose error. No best fit of either surface.
#  3. The supported part of poisson.ply: the faces with at least one vertex whose `unsupported`
#     field is 0 (the complement of what recon counts as unsupported area; the bunny's bottom,
#     which no scan saw, is the unsupported part), written as its own mesh, because `osteon
#     deviation` has no face-mask flag. Sampling that submesh is exactly the metrics library's
#     face mask of mesh a (docs/metrics.md, "Region masks"), so its `mesh_to_reference` is the
#     deviation ours -> zipper over the supported surface; its `reference_to_mesh` is not used
#     (zipper -> ours is measured against our whole surface, which is never cut).
#  4. `osteon deviation SURFACE zipper.ply --json --signed` (Metro, area-weighted, 0.25 mm
#     samples) for the Poisson surface, its supported part and every level; prints the table.
# Environment: OUT=DIR keeps every output there (default: a temporary folder), DEPTH, LOD
# (space-separated EDGE:DISTANCE list), SPACING (sample spacing of the deviation, mm), and
# EXTRA / JOINT as in bench/bunny_recon_poses.sh.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$root/build-bench}"
data="${BUNNY:-$root/../shared/data/scans/stanford_bunny}"
python=/usr/bin/python3
depth="${DEPTH:-9}"
lods="${LOD:-1:0.1}"
spacing="${SPACING:-0.25}"

if [[ -n "${OUT:-}" ]]; then
  work="$OUT"
  mkdir -p "$work"
else
  work="$(mktemp -d "${TMPDIR:-/tmp}/osteon_bunny_surface.XXXXXX")"
  trap 'rm -rf "$work"' EXIT
fi
out="$work/recon"
stages="--depth $depth"
for l in $lods; do stages+=" --lod $l"; done

# 1. The recon and its pose table (builds osteon if BUILD_DIR has none).
OUT="$out" STAGES="$stages" "$root/bench/bunny_recon_poses.sh" "$build"
osteon="$build/app/osteon"
awk -F': ' '/User time/ {u = $2} /System time/ {s = $2} END {printf "osteon recon: CPU %.1f s (user %.1f + sys %.1f)\n", u + s, u, s}' \
  "$out.time.txt"

# 2. bun_zipper.ply into bun000's frame [mm]: write W_0^-1 (row-major, mm), then let osteon convert
# scale metres to mm (--unit m) and apply it (--transform is applied after the unit).
PYTHONPATH="$root/bench" PYTHONDONTWRITEBYTECODE=1 "$python" - "$data/bun.conf" "$work/bun000_from_world.txt" <<'PY'
import sys
import numpy as np
from bunny_conf import world_from_scan

conf_path, out_path = sys.argv[1:]
first_from_world = np.linalg.inv(world_from_scan(conf_path)["bun000"])
np.savetxt(out_path, first_from_world, fmt="%.17g")
PY
"$osteon" convert "$data/bun_zipper.ply" "$work/zipper_bun000.ply" --unit m \
  --transform "$work/bun000_from_world.txt" >/dev/null
"$osteon" info "$work/zipper_bun000.ply" --json >"$work/zipper_info.json"

# 3. The supported part of the Poisson surface.
"$python" - "$out/poisson.ply" "$work/poisson_supported.ply" <<'PY'
import sys
import numpy as np

TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
         "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
         "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}


def read_ply(path):
    """Binary little-endian PLY with a vertex element of scalars and a face element of one list."""
    with open(path, "rb") as f:
        header = []
        while True:
            line = f.readline().decode("ascii").strip()
            header.append(line)
            if line == "end_header":
                break
        body = f.read()
    if "format binary_little_endian 1.0" not in header:
        sys.exit(f"{path}: expected a binary little-endian PLY")
    elements = []
    for line in header:
        w = line.split()
        if w[0] == "element":
            elements.append([w[1], int(w[2]), []])
        elif w[0] == "property":
            elements[-1][2].append(w[1:])
    offset = 0
    vertices = faces = None
    for name, count, props in elements:
        if name == "vertex":
            dtype = np.dtype([(p[1], "<" + TYPES[p[0]]) for p in props])
            vertices = np.frombuffer(body, dtype, count, offset)
            offset += dtype.itemsize * count
        elif name == "face":
            (_, count_t, index_t, _), = props  # one list property
            dtype = np.dtype([("n", "<" + TYPES[count_t]), ("v", "<" + TYPES[index_t], 3)])
            faces = np.frombuffer(body, dtype, count, offset)
            if np.any(faces["n"] != 3):
                sys.exit(f"{path}: not a triangle mesh")
            offset += dtype.itemsize * count
        else:
            sys.exit(f"{path}: unexpected element '{name}'")
    return vertices, faces["v"]


src, dst = sys.argv[1:]
V, F = read_ply(src)
supported = V["unsupported"][F] == 0
keep = F[supported.any(axis=1)]  # recon counts a face unsupported when all three vertices are
used, F_new = np.unique(keep, return_inverse=True)
F_new = F_new.reshape(-1, 3).astype("<i4")
P = np.stack([V["x"][used], V["y"][used], V["z"][used]], axis=1).astype("<f8")
with open(dst, "wb") as f:
    f.write((f"ply\nformat binary_little_endian 1.0\ncomment supported faces of {src}\ncomment unit mm\n"
             f"element vertex {len(P)}\nproperty double x\nproperty double y\nproperty double z\n"
             f"element face {len(F_new)}\nproperty list uchar int vertex_indices\nend_header\n").encode())
    faces = np.zeros(len(F_new), np.dtype([("n", "u1"), ("v", "<i4", 3)]))
    faces["n"] = 3
    faces["v"] = F_new
    f.write(P.tobytes())
    f.write(faces.tobytes())
print(f"supported part of poisson.ply: {len(F_new)} of {len(F)} faces")
PY

# 4. Deviation of each surface from the zipper surface, both ways.
surfaces=("$out/poisson.ply" "$work/poisson_supported.ply")
for f in "$out"/lod_*.ply; do [[ -e "$f" ]] && surfaces+=("$f"); done
reports=()
for s in "${surfaces[@]}"; do
  r="$work/deviation_$(basename "${s%.ply}").json"
  "$osteon" deviation "$s" "$work/zipper_bun000.ply" --json --signed --spacing-mm "$spacing" \
    --tolerance-mm 0.1 0.25 0.5 1 2 >"$r" 2>"$r.stderr"
  reports+=("$r")
done

"$python" - "$depth" "$out.recon.json" "$work/zipper_info.json" "${reports[@]}" <<'PY'
import json, sys

depth, recon_path, zipper_info_path, *reports = sys.argv[1:]
recon = json.load(open(recon_path))
p = recon["stages"]["poisson"]
print(f'poisson: depth {depth} asked, cell {p["cell_width_mm"]:.3f} mm, {p["input_points"]} points '
      f'(median spacing {p["median_spacing_mm"]:.3f} mm), {p["vertices"]} vertices, {p["faces"]} faces, '
      f'closed {p["closed"]}, {p["components"]} components, area {p["area_mm2"]:.0f} mm2, unsupported '
      f'{100 * p["unsupported_area_share"]:.2f}% of the area (> {p["unsupported_distance_mm"]:.3f} mm from the cloud)')
for lvl in recon["stages"].get("levels", []):
    print(f'level {lvl["edge_length_mm"]}:{lvl["distance_mm"]}: ok {lvl["ok"]}, {lvl["faces"]} faces, genus '
          f'{lvl["genus"]}, {100 * lvl["share_angles_at_least_30"]:.2f}% of triangles with all angles >= 30 deg, '
          f'mean edge {lvl["mean_edge_mm"]:.3f} mm')
print("timings [s]: " + ", ".join(f"{k} {v:.1f}" for k, v in recon["timings_s"].items()))
z = json.load(open(zipper_info_path))
t = z["topology"]
print(f"bun_zipper.ply in bun000's frame: extent {' x '.join(f'{v:.1f}' for v in z['extent_mm'])} mm, "
      f"closed {t['closed']}, " + ", ".join(f"{k} {v}" for k, v in t.items() if k != "closed"))


def share(d, tol):
    return next(s["share"] for s in d["share_within"] if abs(s["tolerance_mm"] - tol) < 1e-12)


print(f'{"surface":26s} {"direction":14s} {"mean":>7s} {"RMS":>7s} {"P95":>7s} {"max":>7s} {"bias":>7s} '
      f'{"<=0.5mm":>8s} {">1mm":>7s} {">2mm":>7s} {"area mm2":>9s}')
for r in reports:
    d = json.load(open(r))
    name = d["mesh"]["path"].rsplit("/", 1)[-1].replace(".ply", "")
    for key, label in (("mesh_to_reference", "ours->zipper"), ("reference_to_mesh", "zipper->ours")):
        if name == "poisson_supported" and key == "reference_to_mesh":
            continue  # zipper -> ours is measured against the whole surface (poisson row)
        e = d[key]
        area = d["mesh" if key == "mesh_to_reference" else "reference"]["area_mm2"]
        bias = e["mean_signed_mm"]
        print(f'{name:26s} {label:14s} {e["mean_mm"]:7.4f} {e["rms_mm"]:7.4f} {e["p95_mm"]:7.4f} {e["max_mm"]:7.3f} '
              f'{bias if bias is not None else float("nan"):7.4f} {100 * share(e, 0.5):7.2f}% '
              f'{100 * (1 - share(e, 1)):6.2f}% {100 * (1 - share(e, 2)):6.2f}% {area:9.0f}')
    print(f'{"":26s} {"":14s} samples {d["mesh_to_reference"]["samples"]} / {d["reference_to_mesh"]["samples"]}, '
          f'sign undefined {d["mesh_to_reference"]["sign_undefined"]} / {d["reference_to_mesh"]["sign_undefined"]}, '
          f'Hausdorff {d["hausdorff"]["symmetric_mm"]:.3f} to {d["hausdorff"]["upper_bound_mm"]:.3f} mm')
PY
