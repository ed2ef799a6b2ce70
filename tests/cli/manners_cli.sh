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

# --out naming a folder: said before any work, not as a rename error about a temporary file.
mkdir -p "$tmp/folder"
"$mfdc" simulate --scenario "$repo/data/paper/scenario.json" --out "$tmp/logs" >/dev/null 2>&1 || fail "simulate for the folder check"
check "--out on a folder" "$tmp/folder: is a folder; expected the name of a file" -- \
  "$mfdc" identify "$tmp/logs/osc1.csv" --out "$tmp/folder"
[ -z "$(ls -A "$tmp/folder")" ] || fail "--out on a folder left files in it: $(ls -A "$tmp/folder")"

# validate's two arguments swapped: said so, after the reader's own message.
"$mfdc" identify "$tmp/logs/osc1.csv" --t-end 20 --out "$tmp/osc1.json" >/dev/null 2>&1 || fail "identify for the swap check"
check "validate, arguments swapped" "the arguments look swapped: mfdc validate MODEL.json LOG.csv" -- \
  "$mfdc" validate "$tmp/logs/osc1.csv" "$tmp/osc1.json" --plot "$tmp/none/p.png"

# MPI's options: not in the help of a one-process run, and refused when given there.
if "$mfdc" control --help | grep -q -- "--partition"; then fail "control --help shows --partition outside MPI"; else ok; fi
check "--partition outside MPI" "--partition: applies only to a run under mpirun" -- \
  "$mfdc" control --scenario "$repo/data/paper/scenario.json" --partition metis --out "$tmp/none"
# Sentinel defaults as words.
"$mfdc" control --help | grep -Eq -- "--every [A-Z]+=auto" && ok || fail "--every's default is not shown as auto"

# Help grouped by purpose, every option in a group of the table, and examples in every command's help.
for c in simulate identify validate batch paper scenario control design predict network-identify; do
  "$mfdc" "$c" --help >"$tmp/help" 2>&1 || fail "$c --help exited non-zero"
  grep -q "^Other:" "$tmp/help" && fail "$c --help: options outside the purpose groups: $(sed -n '/^Other:/,/^$/p' "$tmp/help" | tr '\n' ' ')" || ok
  grep -q "^Example" "$tmp/help" && ok || fail "$c --help has no example"
done
"$mfdc" identify --help >"$tmp/help"
for group in Input Library "Smoothing and derivatives" Formulation Optimizer Refinement Output; do
  grep -q "^$group:" "$tmp/help" && ok || fail "identify --help lacks the group '$group'"
done

# --quiet is accepted after the command's name (there is no terminal here, so nothing changes).
if "$mfdc" show "$tmp/none.json" --quiet 2>&1 | grep -q "quiet"; then fail "--quiet after the command refused"; else ok; fi

echo "manners: $pass passed, $fails failed"
[ "$fails" -eq 0 ]
