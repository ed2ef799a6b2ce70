#!/usr/bin/env bash
# CLI tests of the messages about option values (found by tests/fuzz/fuzz_cli_options): each
# names the option as the user typed it, and shows the value escaped and cut (docs/input-rules.md),
# however long or odd the value was.
set -u
mfdc="$1"
root="$2"
source "$(dirname "$0")/cli_checks.bash"

printf 't,x1,x2,u\n0,1,0,0\n0.1,1,0,0\n0.2,1,0,0\n' >"$tmp/log.csv"
long="$(printf '1%.0s' $(seq 3000))"$'\x01'"x"
# A message shows at most about 60 characters of a value: one short line for a 3,000-byte value.
short_line() {  # short_line NAME: the last message is at most 300 bytes
  local bytes
  bytes=$(wc -c <"$tmp/err")
  if [ "$bytes" -gt 300 ]; then fail "$1: a $bytes-byte message: $(head -c 200 "$tmp/err")"; else ok; fi
}

check memory-budget-long "--memory-budget '111111" -- "$mfdc" identify "$tmp/log.csv" --memory-budget "$long" --out "$tmp/none"
short_line memory-budget-long
check block-size-long "--block-size '111111" -- "$mfdc" identify "$tmp/log.csv" --block-size "$long" --out "$tmp/none"
short_line block-size-long
check coupling-long "--coupling 111111" -- "$mfdc" network-identify --logs "$tmp" --coupling "$long" --out "$tmp/none"
short_line coupling-long
check sg-window-long "--sg-window 111111" -- "$mfdc" identify "$tmp/log.csv" --sg-window "$long" --out "$tmp/none"
short_line sg-window-long
check threshold-long "--threshold 111111" -- "$mfdc" identify "$tmp/log.csv" --threshold "$long" --out "$tmp/none"
short_line threshold-long

# The time tolerance is named as the option, not as the library's field (time_step_tolerance).
check time-tolerance "--time-tolerance 2: expected a number in (0, 1)" -- \
  "$mfdc" identify "$tmp/log.csv" --time-tolerance 2 --out "$tmp/none"

# CLI11 reads an empty word as 0, a valid value of --alpha-path (off) and --t-end (all).
check empty-integer "--alpha-path: expected a number, found an empty value" -- \
  "$mfdc" identify "$tmp/log.csv" --alpha-path "" --out "$tmp/none"
check empty-float "--t-end: expected a number, found an empty value" -- "$mfdc" identify "$tmp/log.csv" --t-end "" --out "$tmp/none"

# The layers name the fields they refuse (StlsqOptions::threshold); the command line shows the
# flag that sets each instead (cli/option_names.cpp). No library field name reaches the user.
check_flag() {  # as check, and the message names no library field
  check "$@"
  if grep -q "Options::\|Excitation::\|LogSelection::" "$tmp/err"; then fail "$1: a library field in: $(cat "$tmp/err")"; fi
}
scenario="$root/tests/data/small_scenario.json"
check_flag refine-target "--refine trajectory refines dynamics only (--target dynamics)" -- \
  "$mfdc" identify "$tmp/log.csv" --formulation strong --refine trajectory --target inputs --out "$tmp/none"
check_flag weak-backend "--formulation weak works on the reduced factor; got --backend dense" -- \
  "$mfdc" identify "$tmp/log.csv" --formulation weak --backend dense --out "$tmp/none"
check_flag alpha-path "--alpha-path needs a penalized --optimizer" -- \
  "$mfdc" identify "$tmp/log.csv" --alpha-path 5 --out "$tmp/none"
check_flag refine-segment "--refine-segment 1: expected 0 (automatic) or >= 2" -- \
  "$mfdc" identify "$tmp/log.csv" --refine trajectory --refine-segment 1 --out "$tmp/none"
check_flag excitation-components "--excitation-components 0: expected 1..1000 sines" -- \
  "$mfdc" control --scenario "$scenario" --excitation 1 --excitation-components 0 --out "$tmp/none"
check_flag t-end "--t-end -1: expected a finite number > 0" -- \
  "$mfdc" control --scenario "$scenario" --dynamics true --t-end -1 --out "$tmp/none"

# A flag naming an enum value is read by the value's table while the line is parsed: the same
# message as any refusal, exit 1 and nothing written; a long value is cut.
check optimizer-name "--optimizer foo: expected one of stlsq, lasso, adaptive-lasso, elastic-net or group-lasso" -- \
  "$mfdc" identify "$tmp/log.csv" --optimizer foo --out "$tmp/none"
check input-hold-long "--input-hold 111111" -- "$mfdc" identify "$tmp/log.csv" --input-hold "$long" --out "$tmp/none"
short_line input-hold-long
if [ -e "$tmp/none" ]; then fail "a refused run wrote $tmp/none"; else ok; fi

echo "option_messages_cli: $pass passed, $fails failed"
[ "$fails" -eq 0 ]
