# Shared helpers for the CLI cases (sourced, not run). Each case gets the
# dfxtool path as $1 and works in a private temporary folder.
set -u
DFXTOOL="$1"
WORK="$(mktemp -d)"
trap 'rm -rf "$WORK"' EXIT
cd "$WORK"
FAILED=0
PASSED=0
CFG="${DFX_SOURCE_DIR}/ocio_configs/dfx/config.ocio"

pass() { PASSED=$((PASSED + 1)); }
fail() { echo "FAIL: $*"; FAILED=$((FAILED + 1)); }

# run_dfx NAME ARGS... : runs dfxtool, keeps rc in $RC and output in $OUT
run_dfx() {
  OUT="$("$DFXTOOL" "$@" 2>&1)"
  RC=$?
}

expect_rc() {   # expect_rc WANT LABEL
  if [ "$RC" -eq "$1" ]; then pass; else fail "$2: exit $RC, wanted $1. Output:"; echo "$OUT"; fi
}
expect_out() {  # expect_out SUBSTRING LABEL
  if printf '%s' "$OUT" | grep -qF -- "$1"; then pass; else fail "$2: output lacks '$1'. Output:"; echo "$OUT"; fi
}
expect_no_file() {  # expect_no_file PATH LABEL
  if [ -e "$1" ]; then fail "$2: $1 exists"; else pass; fi
  if ls -a "$(dirname "$1")" 2>/dev/null | grep -q dfxtmp; then fail "$2: temporary file left behind"; else pass; fi
}
finish() {
  echo "$PASSED passed, $FAILED failed"
  [ "$FAILED" -eq 0 ]
}
