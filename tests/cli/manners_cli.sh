#!/usr/bin/env bash
# The command line's manners: --version, and "did you mean" for a mistyped command or option.
set -u
mfdc="$1"
repo="$2"
source "$repo/tests/cli/cli_checks.bash"

# --version: the project's version from CMakeLists.txt, a commit, the build type, the optional parts.
version="$(sed -n 's/^project(mfdc VERSION \([0-9.]*\).*/\1/p' "$repo/CMakeLists.txt")"
if out="$("$mfdc" --version 2>&1)"; then
  first="$(printf '%s\n' "$out" | head -1)"
  re="^mfdc ${version//./\\.} \\(commit ([0-9a-f]{7,}|unknown), "
  [[ "$first" =~ $re ]] || fail "--version first line: '$first' (version $version)"
  [[ "$first" =~ (Release|Debug|RelWithDebInfo|MinSizeRel|default)\ build\)$ ]] || fail "--version build type: '$first'"
  printf '%s\n' "$out" | grep -Eqx 'MPI: (yes|no), METIS: (yes|no)' || fail "--version optional parts: '$out'"
  ok
else
  fail "--version exited non-zero: $out"
fi

check "mistyped command" "unknown command 'idenitfy'; did you mean 'identify'?" -- "$mfdc" idenitfy log.csv --out "$tmp/none"
check "mistyped option" "unknown option '--treshold' for 'mfdc identify'; did you mean '--threshold'?" -- \
  "$mfdc" identify log.csv --treshold 0.1 --out "$tmp/none"
check "mistyped option with =" "unknown option '--treshold' for 'mfdc identify'; did you mean '--threshold'?" -- \
  "$mfdc" identify log.csv --treshold=0.1 --out "$tmp/none"
check "option prefix" "unknown option '--excitation-comp' for 'mfdc control'; did you mean '--excitation-components'?" -- \
  "$mfdc" control --scenario s.json --excitation-comp 3 --out "$tmp/none"
check "tied candidates" "did you mean '--rtol' or '--atol'?" -- \
  "$mfdc" control --scenario s.json --xtol 1 --out "$tmp/none"
# Nothing close: no guess, but still the command's name.
check "unknown command, nothing close" "unknown command 'zzzzzzzz'" -- "$mfdc" zzzzzzzz
if "$mfdc" zzzzzzzz 2>&1 | grep -q "did you mean"; then fail "a suggestion for a name close to nothing"; else ok; fi
check "unknown option, nothing close" "unknown option '--qqqqqqqq' for 'mfdc simulate'" -- \
  "$mfdc" simulate --scenario s.json --qqqqqqqq --out "$tmp/none"
# A correct command line with a genuine error keeps CLI11's own message.
check "missing required option" "--out is required" -- "$mfdc" simulate --scenario s.json

echo "manners: $pass passed, $fails failed"
[ "$fails" -eq 0 ]
