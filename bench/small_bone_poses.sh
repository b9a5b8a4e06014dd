#!/usr/bin/env bash
# Pose accuracy of `osteon recon` on every fixture bone (tibia, fibula, talus, patella) at several
# scanner densities, with landmarks and without (automatic coarse alignment), against the truth
# of the virtual scanner: issue 4's "rotation error under 0.01 degrees and translation error under
# 0.01 mm against the true poses, with landmarks and without".
#
#   bench/small_bone_poses.sh [BUILD_DIR]     (default BUILD_DIR: build-bench beside this folder)
#
# What it does (deterministic: same table every run but for the times):
#  1. Builds `osteon` as bench/recon_paper_scale.sh does (unless OSTEON names a built binary).
#  2. For every bone in BONES, spacing in SPACINGS and seed in SEEDS, in a temporary folder deleted
#     at exit: `osteon scan-sim` (that seed, two passes turned 180 degrees, 35 micron noise, 0.1%
#     outliers, slab and three plasticine blobs, random pass poses: the defaults), with four
#     landmarks (the mesh's extreme vertices, bench/recon_truth.py) carried into each pass frame.
#  3. `osteon recon` on the two raw passes, once with the landmarks and once without, stopping
#     after the alignment (--no-poisson --no-outlier-filter), under /usr/bin/time -v.
#  4. Pass 2's pose against the truth (bench/recon_truth.py pose-error).
# Columns: rotation error [deg], and its component about the bone's long axis (signed; the axis a
# long thin bone constrains least); error at the bone [mm]: the largest displacement of a bone-mesh
# vertex by the found pose against the true one (the issue's translation error, read where it
# matters); error at the pass 2 origin [mm] (|t_found - t_true|: includes the rotation error's
# lever over the ~300-500 mm from the random pass origin to the bone); ICP iterations; ICP RMS;
# align [s] (wall, the pipeline's `align pass 2` step: landmarks or coarse + ICP); CPU [s] (user +
# sys of the whole recon process). A failed recon (e.g. a coarse alignment refused as ambiguous)
# prints its failure instead of numbers: never a pose.
# Environment: BONES (default "tibia fibula talus patella"), SPACINGS (default "1 0.5 0.27" mm),
# SEEDS (default "1"; scan-sim's seed, which draws the pass poses and the noise, and recon's),
# SIM_FLAGS (extra scan-sim flags, e.g. "--noise-mm 0 --outlier-fraction 0"), RECON_FLAGS (extra
# recon flags, e.g. "--no-symmetric-normals"), OSTEON (a built osteon binary: no build).
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$root/build-bench}"
bones="${BONES:-tibia fibula talus patella}"
spacings="${SPACINGS:-1 0.5 0.27}"
seeds="${SEEDS:-1}"
sim_flags="${SIM_FLAGS:-}"
recon_flags="${RECON_FLAGS:-}"
python=/usr/bin/python3   # as recon_paper_scale.sh: a python3 earlier on PATH may lack numpy
truth="$root/bench/recon_truth.py"

if [[ -n "${OSTEON:-}" ]]; then
  osteon="$OSTEON"
else
  source "$root/bench/lib.sh"
  build_targets "$build" osteon
  osteon="$build/app/osteon"
fi

work="$(mktemp -d "${TMPDIR:-/tmp}/osteon_small_bone_poses.XXXXXX")"
trap 'rm -rf "$work"' EXIT

cpu_s() { awk -F': ' '/User time/ {u = $2} /System time/ {s = $2} END {printf "%.1f", u + s}' "$1"; }
json() { "$python" -c "import json,sys; j=json.load(open(sys.argv[1])); print(eval(sys.argv[2], {}, {'j': j}))" "$1" "$2"; }

echo "osteon pose accuracy on the fixture bones: seeds $seeds, spacings $spacings mm, $(nproc) cores${sim_flags:+, scan-sim $sim_flags}${recon_flags:+, recon $recon_flags}"
echo "command: $0 $*   (BONES=\"$bones\" SPACINGS=\"$spacings\" SEEDS=\"$seeds\")"
echo
printf '%-8s %7s %4s %9s %4s %9s %9s %9s %10s %6s %7s %8s %6s\n' "bone" "spacing" "seed" "points" "lm" "rot deg" \
  "about deg" "bone mm" "origin mm" "iters" "RMS mm" "align s" "CPU s"
for b in $bones; do
  mesh="$root/fixtures/bones/${b}_L_VHF.ply"
  [[ -f "$mesh" ]] || { echo "error: no fixture bone '$mesh'" >&2; exit 1; }
  "$python" "$truth" landmarks "$mesh" >"$work/$b.landmarks.csv"
  for s in $spacings; do
   for seed in $seeds; do
    sim="$work/$b-$s-$seed"
    # shellcheck disable=SC2086  # SIM_FLAGS is a list of flags
    "$osteon" scan-sim "$mesh" --out "$sim" --passes 2 --spacing-mm "$s" --seed "$seed" \
      --landmarks "$work/$b.landmarks.csv" $sim_flags >/dev/null
    "$python" "$truth" pass-landmarks "$sim/truth.json" "$sim"
    points="$(json "$sim/truth.json" "sum(p['points'] for p in j['passes'])")"
    for lm in yes no; do
      lm_flags=()
      [[ $lm == yes ]] && lm_flags=(--landmarks "$sim/pass1_landmarks.csv" --landmarks "$sim/pass2_landmarks.csv")
      out="$sim/recon-$lm"
      # shellcheck disable=SC2086
      if /usr/bin/time -v -o "$out.time" "$osteon" recon --scan "$sim/pass1.ply" --scan "$sim/pass2.ply" \
          "${lm_flags[@]}" --no-poisson --no-outlier-filter --seed "$seed" $recon_flags --out "$out" \
          --json --quiet >"$out.json" 2>"$out.err"; then
        "$python" "$truth" pose-error "$sim/truth.json" "$out/poses.json" "$mesh" >"$out.pose.json"
        printf '%-8s %7s %4s %9s %4s %9.5f %9.5f %9.5f %10.5f %6s %7.4f %8.2f %6s\n' "$b" "$s" "$seed" "$points" "$lm" \
          "$(json "$out.pose.json" "j['rotation_error_deg']")" "$(json "$out.pose.json" "j['rotation_about_long_axis_deg']")" "$(json "$out.pose.json" "j['max_vertex_displacement_mm']")" \
          "$(json "$out.pose.json" "j['translation_error_mm']")" "$(json "$out.json" "j['stages']['align'][1]['icp']['iterations']")" \
          "$(json "$out.json" "j['stages']['align'][1]['icp']['rms_mm']")" \
          "$(json "$out.json" "j['timings_s']['align pass 2']")" "$(cpu_s "$out.time")"
      else
        # recon's one-line failure (the pass, the stage, the diagnostic), without the temporary folder.
        printf '%-8s %7s %4s %9s %4s   recon failed: %s\n' "$b" "$s" "$seed" "$points" "$lm" \
          "$({ json "$out.json" "j['failure']" 2>/dev/null || tail -1 "$out.err"; } | sed "s#$work/##g")"
      fi
    done
    rm -rf "$sim"
   done
  done
done
