# Shared set-up of the bench scripts; sourced after they set `root` (the project) and `python`.

# build_targets BUILD TARGET...: configures BUILD (Release, benchmarks on) if it has no
# build.ninja yet, then builds only the given targets.
build_targets() {
  local build="$1"
  shift
  if [[ ! -f "$build/build.ninja" ]]; then
    cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DOSTEON_BUILD_BENCHMARKS=ON >/dev/null
  fi
  ninja -C "$build" -j2 "$@" >/dev/null
}

# require_open3d: Open3D is the peer these benches time; without it they stop with the fix.
require_open3d() {
  "$python" -c "import open3d" 2>/dev/null ||
    { echo "error: $python has no open3d (apt-get install python3-open3d)" >&2; exit 1; }
}
