# Shared by the CLI test scripts that source it (not a test itself: ctest runs tests/cli/*.sh).
# A scratch folder $tmp removed on exit, pass/fail counters, and
#   check NAME EXPECTED_SUBSTRING -- command...
# which expects exit code 1, a one-line message on stderr containing the substring, and nothing
# written to $tmp/none.
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
fails=0
pass=0
fail() { echo "FAIL $*"; fails=$((fails + 1)); }
ok() { pass=$((pass + 1)); }
check() {
  local name="$1" want="$2"
  shift 3
  "$@" >"$tmp/stdout" 2>"$tmp/err"
  local rc=$?
  if [ "$rc" -ne 1 ]; then fail "$name: exit code $rc, expected 1"; return; fi
  if ! grep -qF -- "$want" "$tmp/err"; then fail "$name: stderr lacks '$want':"; cat "$tmp/err"; return; fi
  if [ "$(wc -l <"$tmp/err")" -ne 1 ]; then fail "$name: expected a one-line message:"; cat "$tmp/err"; return; fi
  if [ -e "$tmp/none" ]; then fail "$name: output was written"; rm -rf "$tmp/none"; return; fi
  ok
}
