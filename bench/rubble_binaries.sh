# shellcheck shell=bash
# Sourced by the bench scripts: rubble_binaries ARG... sets the array `bins` to the rubble
# binary of each argument (a build directory, or the binary itself), or exits with a one-line
# error naming the one that is neither, or two that load the same engine library.
rubble_binaries() {
  bins=()
  local b
  for b in "$@"; do
    if [[ -d $b ]]; then b=$b/apps/rubble; fi
    [[ -x $b ]] || { echo "$0: no rubble binary at $b" >&2; exit 2; }
    bins+=("$b")
  done
  # The libraries are shared: a binary copied out of a build folder still loads that folder's
  # librubble_physics.so (its RUNPATH), which a rebuild replaced. Two binaries that load the same
  # one run the same engine (docs/PERFORMANCE.md, "How to benchmark": install the baseline).
  local -A seen=()
  local lib
  for b in "${bins[@]}"; do
    lib=$(ldd "$b" 2>/dev/null | awk '/librubble_physics/ {print $3}')
    [[ -n $lib ]] || continue  # a static build
    lib=$(readlink -f "$lib")
    if [[ -n ${seen[$lib]:-} ]]; then
      echo "$0: ${seen[$lib]} and $b load the same engine library $lib (keep a baseline with cmake --install BUILD --prefix DIR, then DIR/bin/rubble)" >&2
      exit 2
    fi
    seen[$lib]=$b
  done
}
