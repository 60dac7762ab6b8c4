# shellcheck shell=bash
# Sourced by the bench scripts: rubble_binaries ARG... sets the array `bins` to the rubble
# binary of each argument (a build directory, or the binary itself), or exits with a one-line
# error naming the one that is neither.
rubble_binaries() {
  bins=()
  local b
  for b in "$@"; do
    if [[ -d $b ]]; then b=$b/apps/rubble; fi
    [[ -x $b ]] || { echo "$0: no rubble binary at $b" >&2; exit 2; }
    bins+=("$b")
  done
}
