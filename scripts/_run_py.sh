# Sourced by the thin script wrappers: enter the environment and run scripts/py/<name>.py.
# shellcheck source=scripts/_env.sh
source "$(dirname "${BASH_SOURCE[0]}")/_env.sh"
# shellcheck source=scripts/_filter_nanobind.sh
source "$PREGRASP_ROOT/scripts/_filter_nanobind.sh"
run_filtered python "$PREGRASP_ROOT/scripts/py/$(basename "$0").py" "$@"
exit $?
