# Sourced helper: `run_filtered CMD...` runs CMD with nanobind's exit-time "leaked ..." report
# (noise from the OMPL bindings, not a leak of ours) removed from stderr; returns CMD's status.
run_filtered() {
  local rc
  "$@" 2> >(grep --line-buffered -v -E '^(nanobind: |  ?- leaked |  ?- \.\.\. skipped remainder|See https://nanobind)' >&2) && rc=0 || rc=$?
  [ -n "${!:-}" ] && wait "$!" 2>/dev/null || true  # let the filter drain
  return "$rc"
}
