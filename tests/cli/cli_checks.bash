# Shared by the CLI test scripts that source it (not a test itself: ctest runs tests/cli/*.sh and,
# with MPI, tests/distributed/*.sh).
# A scratch folder $tmp removed on exit, pass/fail counters, and
#   check NAME EXPECTED_SUBSTRING -- command...
# which expects exit code 1, a one-line message on stderr containing the substring (other lines
# allowed only when they are notes, "mfdc: note: ...", and check_notes=1), and nothing written
# to $check_output (default $tmp/none; nor a temporary file beside it, $check_output.*); and
# summary.csv helpers for the batch tests.
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
fails=0
pass=0
fail() { echo "FAIL $*"; fails=$((fails + 1)); }
ok() { pass=$((pass + 1)); }
check_output="$tmp/none"
check_notes=0
check() {
  local name="$1" want="$2"
  shift 3
  rm -rf -- "$check_output"
  "$@" >"$tmp/stdout" 2>"$tmp/err"
  local rc=$?
  local lines
  if [ "$check_notes" = 1 ]; then lines=$(grep -vc '^mfdc: note' "$tmp/err"); else lines=$(wc -l <"$tmp/err"); fi
  if [ "$rc" -ne 1 ]; then fail "$name: exit code $rc, expected 1"; return; fi
  if ! grep -qF -- "$want" "$tmp/err"; then fail "$name: stderr lacks '$want':"; cat "$tmp/err"; return; fi
  if [ "$lines" -ne 1 ]; then fail "$name: expected a one-line message:"; cat "$tmp/err"; return; fi
  if compgen -G "$check_output*" >/dev/null; then fail "$name: output was written"; rm -rf -- "$check_output"*; return; fi
  ok
}

# summary.csv as tab-separated fields, RFC 4180 quoting undone.
fields() {
  awk '{
    out = ""; f = ""; q = 0; n = length($0)
    for (i = 1; i <= n; i++) {
      c = substr($0, i, 1)
      if (q) {
        if (c == "\"") { if (substr($0, i + 1, 1) == "\"") { f = f c; i++ } else q = 0 } else f = f c
      } else if (c == "\"") q = 1
      else if (c == ",") { out = out f "\t"; f = "" }
      else f = f c
    }
    print out f
  }' "$1"
}
# The summary field COLUMN (1-based) of the row whose log is LOG: field FILE LOG COLUMN.
field() { fields "$1" | awk -F'\t' -v want="$2" -v c="$3" '$1 == want { print $c; found = 1 } END { exit !found }'; }
