#!/usr/bin/env bash
# The real-scan check of issue 4: `osteon recon` on the ten raw Stanford bunny range scans
# (../shared/data/scans/stanford_bunny/, metres, no landmarks, no initial poses), its poses
# against the registration Stanford published in bun.conf.
#
#   bench/bunny_recon_poses.sh [BUILD_DIR]     (default BUILD_DIR: build-bench beside this folder)
#
# What it does (deterministic: same numbers every run, timings aside):
#  1. Builds `osteon` (Release) unless BUILD_DIR already has it.
#  2. `osteon recon --unit m --no-clean --seed 1 --align-reference best --no-poisson` on the ten
#     scans (bun000 first: the frame), normals from each range grid's triangulation, automatic
#     coarse alignment of every pass onto the earlier pass it overlaps most, ICP, then the joint
#     refinement of all poses (unless JOINT=off: `--no-joint`). (The scans have no support slab;
#     with the cluster clean, or with seed 0, one coarse alignment is refused as ambiguous and the
#     run stops there: docs/recon.md, "Joint refinement", bunny.)
#  3. bun.conf: p_world = R(q)^T p + t for each scan (q = (qx, qy, qz, qw) as written, t in
#     metres; docs/recon.md, "Coarse alignment", found R(q)^T, not R(q), to be the convention;
#     bench/bunny_conf.py reads it).
#     The true first_from_pass[k] = W_0^-1 W_k, with W_k that map, expressed in mm.
#  4. Prints one row per pass: its reference pass, the rotation error [deg] of the found pose
#     against bun.conf's, the error at the pass's own centroid [mm] (the displacement that
#     matters for the surface) and at the pass origin [mm], before (pairwise) and after the joint
#     refinement; then the joint refinement's pair table (RMS and overlap before/after).
# Environment: OUT=DIR keeps the recon outputs there (default: a temporary folder), EXTRA="..."
# more osteon recon flags, JOINT=off skips the joint refinement, STAGES="..." replaces
# `--no-poisson` (e.g. STAGES="--depth 9 --lod 0.5:0.05" for the surface: bench/bunny_recon_surface.sh).
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$root/build-bench}"
data="${BUNNY:-$root/../shared/data/scans/stanford_bunny}"
python=/usr/bin/python3

if [[ ! -x "$build/app/osteon" ]]; then
  source "$root/bench/lib.sh"
  build_targets "$build" osteon
fi
osteon="$build/app/osteon"

if [[ -n "${OUT:-}" ]]; then
  out="$OUT"
else
  work="$(mktemp -d "${TMPDIR:-/tmp}/osteon_bunny.XXXXXX")"
  trap 'rm -rf "$work"' EXIT
  out="$work/out"
fi
scans=(bun000 bun045 bun090 bun180 bun270 bun315 chin ear_back top2 top3)
args=()
for s in "${scans[@]}"; do args+=(--scan "$data/$s.ply"); done
joint=()
if [[ "${JOINT:-on}" == off ]]; then joint=(--no-joint); fi
# shellcheck disable=SC2086
/usr/bin/time -v "$osteon" recon "${args[@]}" --unit m --no-clean --seed 1 --align-reference best ${STAGES---no-poisson} "${joint[@]}" \
  --out "$out" --json ${EXTRA:-} >"$out.recon.json" 2>"$out.time.txt" || { tail -5 "$out.time.txt" >&2; exit 1; }
wall="$(awk -F': ' '/Elapsed \(wall clock\)/ {print $2}' "$out.time.txt")"
peak_kb="$(awk -F': ' '/Maximum resident set size/ {print $2}' "$out.time.txt")"
echo "osteon recon: wall $wall, peak $((peak_kb / 1024)) MB"

PYTHONPATH="$root/bench" PYTHONDONTWRITEBYTECODE=1 "$python" - "$data/bun.conf" "$out/poses.json" "$out.recon.json" "${scans[@]}" <<'PY'
import json, math, sys
import numpy as np
from bunny_conf import world_from_scan  # bench/bunny_conf.py: p_world = R(q)^T p + t, mm

conf_path, poses_path, recon_path, *scans = sys.argv[1:]
world = world_from_scan(conf_path)
poses = json.load(open(poses_path))["passes"]
recon = json.load(open(recon_path))
W0inv = np.linalg.inv(world[scans[0]])


def errors(T, truth, centroid):
    D = T[:3, :3] @ truth[:3, :3].T
    angle = math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(D) - 1) / 2))))
    at_centroid = np.linalg.norm((T[:3, :3] @ centroid + T[:3, 3]) - (truth[:3, :3] @ centroid + truth[:3, 3]))
    at_origin = np.linalg.norm(T[:3, 3] - truth[:3, 3])
    return angle, at_centroid, at_origin


# Centroid of each pass in its own frame [mm], from the ASCII range-image PLY (vertex x y z first).
def centroid_of(path):
    with open(path) as f:
        n = 0
        for line in f:
            if line.startswith("element vertex"):
                n = int(line.split()[2])
            if line.strip() == "end_header":
                break
        P = np.array([[float(v) for v in f.readline().split()[:3]] for _ in range(n)])
    return P.mean(axis=0) * 1000.0


data_dir = conf_path.rsplit("/", 1)[0]
print(f'{"pass":9s} {"ref":9s} {"pair rot°":>10s} {"pair @c mm":>10s} {"pair @0 mm":>10s} '
      f'{"joint rot°":>10s} {"joint @c mm":>11s} {"joint @0 mm":>11s}')
rows = []
for k, s in enumerate(scans):
    p = poses[k]
    truth = W0inv @ world[s]
    T = np.array(p["first_from_pass"])
    pair = np.array(p.get("pairwise_first_from_pass", p["first_from_pass"]))
    c = centroid_of(f"{data_dir}/{s}.ply")
    ref = scans[p["reference_pass"] - 1] if k > 0 else "-"
    e_pair = errors(pair, truth, c)
    e_joint = errors(T, truth, c)
    rows.append((e_pair, e_joint))
    print(f'{s:9s} {ref:9s} {e_pair[0]:10.4f} {e_pair[1]:10.4f} {e_pair[2]:10.4f} '
          f'{e_joint[0]:10.4f} {e_joint[1]:11.4f} {e_joint[2]:11.4f}')
if len(rows) > 1:
    for i, name in ((0, "pairwise"), (1, "joint")):
        rot = [r[i][0] for r in rows[1:]]
        cen = [r[i][1] for r in rows[1:]]
        print(f'{name:9s} rotation error mean {np.mean(rot):.4f} max {np.max(rot):.4f} deg; '
              f'at the centroid mean {np.mean(cen):.4f} max {np.max(cen):.4f} mm')
joint = recon.get("stages", {}).get("joint")
if joint:
    print(f'joint: converged {joint["converged"]}, {joint["iterations"]} outer iterations, '
          f'{joint["linked_pairs"]} linked pairs, {joint["residuals"]} residuals')
    print(f'{"pair":20s} {"linked":6s} {"overlap":>15s} {"RMS mm":>17s}')
    for q in joint["pairs"]:
        if not q["linked"]:
            continue
        name = f'{scans[q["moving_pass"] - 1]}->{scans[q["fixed_pass"] - 1]}'
        print(f'{name:20s} {"yes":6s} {q["overlap_before"]:7.3f}->{q["overlap_after"]:6.3f} '
              f'{q["rms_before_mm"]:8.4f}->{q["rms_after_mm"]:7.4f}')
PY
