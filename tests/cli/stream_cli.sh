#!/usr/bin/env bash
# CLI tests of identify reading a log in blocks: --stream (and a log larger than --memory-budget)
# gives the model of the in-memory path, the same refusals for bad logs, and bad sizes are
# refused naming the option.
set -u
mfdc="$1"
root="$2"
source "$root/tests/cli/cli_checks.bash"
check_output="$tmp/model.json"
# The coefficients of a model file, one "equation term value" per line, sorted.
coefficients() {
  awk '/"coefficients"/ { on = 1; next } on && /^  }/ { on = 0 }
       on && /^    "[^"]+": \{/ { split($0, a, "\""); eq = a[2]; next }
       on && /^      "/ { split($0, a, "\""); v = $0; sub(/^[^:]*: */, "", v); sub(/,$/, "", v); print eq, a[2], v }' "$1" | sort
}
# Same terms and values within 1e-9 (absolute).
same_coefficients() {
  join <(coefficients "$1" | awk '{ print $1 "|" $2, $3 }') <(coefficients "$2" | awk '{ print $1 "|" $2, $3 }') -a1 -a2 |
    awk '{ n++; if (NF != 3) bad = 1; d = $2 - $3; if (d < 0) d = -d; if (d > 1e-9) bad = 1 } END { exit (bad || n == 0) }'
}
fit_field() { grep -o "\"$2\": [0-9]*" "$1" | head -1; }

cat >"$tmp/scenario.json" <<'JSON'
{"format": "mfdc-scenario/1", "sample_time": 1e-3, "duration": 30,
 "inputs_schedule": [{"type": "random", "t_start": 0, "t_end": 15, "hold": 0.2, "amplitude": 1, "seed": 9},
                     {"type": "sinusoid", "t_start": 15, "t_end": 30, "amplitude": 1, "frequency": 0.3}],
 "agents": [{"name": "osc", "model": "linear", "A": [[-0.2, 3], [-2, -0.41]], "B": [[1], [0]], "x0": [-0.5, 0.8]}]}
JSON
"$mfdc" simulate --scenario "$tmp/scenario.json" --out "$tmp/logs" >/dev/null || { echo "FAIL simulate"; exit 1; }
log="$tmp/logs/osc.csv"

# In memory, then in blocks of 4 KiB (hundreds of blocks), with and without a t_end cut.
for args in "" "--t-end 17.3" "--sg-window 31 --derivative savgol"; do
  # shellcheck disable=SC2086
  if ! "$mfdc" identify "$log" $args --out "$tmp/memory.json" >"$tmp/memory.out" 2>"$tmp/err"; then fail "in memory ($args)"; continue; fi
  # shellcheck disable=SC2086
  if ! "$mfdc" identify "$log" $args --stream --block-size 4K --out "$tmp/stream.json" >"$tmp/stream.out" 2>"$tmp/err"; then
    fail "stream ($args)"; continue
  fi
  grep -q "read in blocks" "$tmp/stream.out" || fail "stream ($args) did not say it read in blocks"
  ! grep -q "read in blocks" "$tmp/memory.out" || fail "in memory ($args) says it read in blocks"
  if same_coefficients "$tmp/memory.json" "$tmp/stream.json"; then pass=$((pass + 1)); else
    fail "stream ($args) gives another model"; diff <(coefficients "$tmp/memory.json") <(coefficients "$tmp/stream.json"); fi
  for field in samples rows segments input_jumps; do
    [ "$(fit_field "$tmp/memory.json" $field)" = "$(fit_field "$tmp/stream.json" $field)" ] || fail "stream ($args): $field differs"
  done
  cmp -s <(grep -v "^#" "$tmp/memory.out") <(grep -v "^#" "$tmp/stream.out") || fail "stream ($args): other equations"
  [ -z "$args" ] && cp "$tmp/memory.json" "$tmp/default.json"
done
# The comparison can fail: another smoothing gives coefficients that differ by more than 1e-9.
! same_coefficients "$tmp/default.json" "$tmp/memory.json" && pass=$((pass + 1)) || fail "the model comparison cannot tell models apart"
# A log larger than the budget is read in blocks without --stream; a smaller one is not.
"$mfdc" identify "$log" --memory-budget 64K --block-size 64K --out "$tmp/auto.json" >"$tmp/out" 2>"$tmp/err" || fail "budget run"
grep -q "read in blocks" "$tmp/out" && pass=$((pass + 1)) || fail "a log over --memory-budget was not read in blocks"
same_coefficients "$tmp/auto.json" "$tmp/default.json" && pass=$((pass + 1)) || fail "the model over --memory-budget differs"
"$mfdc" identify "$log" --memory-budget 2G --out "$tmp/auto.json" >"$tmp/out" 2>"$tmp/err" || fail "large budget run"
! grep -q "read in blocks" "$tmp/out" && pass=$((pass + 1)) || fail "a log under --memory-budget was read in blocks"

# Bad sizes name the option and the value.
check budget-unit "--memory-budget '12X'" -- "$mfdc" identify "$log" --memory-budget 12X --out "$tmp/model.json"
check budget-negative "--memory-budget '-5M'" -- "$mfdc" identify "$log" --memory-budget=-5M --out "$tmp/model.json"
check budget-zero "--memory-budget '0'" -- "$mfdc" identify "$log" --memory-budget 0 --out "$tmp/model.json"
check budget-empty "--memory-budget ''" -- "$mfdc" identify "$log" --memory-budget "" --out "$tmp/model.json"
check budget-huge "--memory-budget '9000000T'" -- "$mfdc" identify "$log" --memory-budget 9000000T --out "$tmp/model.json"
check block-size "--block-size 'many'" -- "$mfdc" identify "$log" --stream --block-size many --out "$tmp/model.json"
for good in 512M 2G 1.5GiB 64kb 1048576; do
  "$mfdc" identify "$log" --memory-budget "$good" --out "$tmp/ok.json" >/dev/null 2>"$tmp/err" && pass=$((pass + 1)) || fail "--memory-budget $good refused"
done
# Streaming needs the reduced backend and a file it can read twice.
check stream-dense "--backend dense" -- "$mfdc" identify "$log" --stream --backend dense --out "$tmp/model.json"
check stream-pipe "not a regular file" -- bash -c "cat '$log' | '$mfdc' identify /dev/stdin --stream --out '$tmp/model.json'"
# Bad logs are refused with the in-memory path's message, line and column.
head -3000 "$log" >"$tmp/short.csv"
cp "$tmp/short.csv" "$tmp/token.csv"; sed -i '2500s/^\([^,]*\),[^,]*,/\1,abc,/' "$tmp/token.csv"
awk -F, 'NR == 41 { t = $1 } NR == 42 { $1 = t } { print }' OFS=, "$tmp/short.csv" >"$tmp/time.csv"
awk -F, 'NR != 2600' OFS=, "$tmp/short.csv" >"$tmp/gap.csv"
for bad in token time; do
  "$mfdc" identify "$tmp/$bad.csv" --out "$tmp/model.json" >/dev/null 2>"$tmp/memory.err"
  check "stream-$bad" "$(cat "$tmp/memory.err")" -- "$mfdc" identify "$tmp/$bad.csv" --stream --block-size 1K --out "$tmp/model.json"
done
# A dropped sample, a step of twice the median: a gap, taken in blocks as in memory (the same
# coefficients to rounding, and the gap said).
"$mfdc" identify "$tmp/gap.csv" --out "$tmp/gap-memory.json" >/dev/null 2>&1
if "$mfdc" identify "$tmp/gap.csv" --stream --block-size 1K --out "$tmp/gap-stream.json" >"$tmp/out" 2>"$tmp/err" &&
  grep -q "1 gap in the time" "$tmp/out"; then
  difference=$(jq -n --slurpfile a "$tmp/gap-memory.json" --slurpfile b "$tmp/gap-stream.json" \
    '[$a[0].coefficients | paths(numbers)] | map(. as $q | ($a[0].coefficients | getpath($q)) - ($b[0].coefficients | getpath($q)) | fabs) | max')
  awk -v d="$difference" 'BEGIN { exit !(d + 0 < 1e-9) }' && pass=$((pass + 1)) || fail "stream-gap: coefficients differ by $difference"
else
  fail "stream-gap: $(cat "$tmp/err" "$tmp/out")"
fi
check stream-missing-column "no column 'x9'" -- "$mfdc" identify "$log" --stream --states x1,x9 --out "$tmp/model.json"

echo "$pass passed, $fails failed"
[ "$fails" -eq 0 ]
