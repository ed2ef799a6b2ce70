#!/usr/bin/env bash
# CLI tests of show and predict: a model holding an agent's true coefficients, simulated by
# predict under the agent's logged input, gives the states simulate logged (two independent RK4
# paths, the same zero-order hold); show prints its equations; bad input is refused.
set -u
mfdc="$1"
root="$2"
source "$root/tests/cli/cli_checks.bash"

scenario="$root/tests/data/small_scenario.json"
"$mfdc" simulate --scenario "$scenario" --out "$tmp/logs" >/dev/null || fail "simulate"
# The true model of the scenario's first agent, as a model file.
jq '.agents[0] as $a | {format: "mfdc-model/1", kind: "dynamics", states: ["x1", "x2"], inputs: ["u"],
    terms: ["x1", "x2", "u"],
    coefficients: {x1: {x1: $a.A[0][0], x2: $a.A[0][1], u: $a.B[0][0]}, x2: {x1: $a.A[1][0], x2: $a.A[1][1]}},
    fit: {}, options: {}}' "$scenario" >"$tmp/true.json"
name=$(jq -r '.agents[0].name' "$scenario")
x0=$(jq -r '.agents[0].x0 | map(tostring) | join(",")' "$scenario")

"$mfdc" show "$tmp/true.json" >"$tmp/show" 2>&1 || fail "show"
grep -q "^dx1/dt = " "$tmp/show" && grep -q "^dx2/dt = " "$tmp/show" && ok || fail "show: no equations: $(cat "$tmp/show")"

if "$mfdc" predict "$tmp/true.json" --x0 "$x0" --input "$tmp/logs/$name.csv" --out "$tmp/pred.csv" >/dev/null 2>"$tmp/err"; then
  worst=$(paste -d, "$tmp/logs/$name.csv" "$tmp/pred.csv" | awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) col[$i] = col[$i] ? col[$i] : i; next }
    { n = NF / 2; for (c = 2; c <= 3; c++) { d = $c - $(n + c); if (d < 0) d = -d; if (d > w) w = d } } END { printf "%.3g", w }')
  awk -v w="$worst" -v r="$(wc -l <"$tmp/pred.csv")" 'BEGIN { exit !(w != "" && w < 1e-9 && r > 1000) }' && ok || fail "predict against the logged states: max |dx| $worst"
else
  fail "predict --input: $(cat "$tmp/err")"
fi
"$mfdc" predict "$tmp/true.json" --x0 "$x0" --input-const 0 --t-end 2 --step 0.5 --out "$tmp/const.csv" >/dev/null || fail "predict --input-const"
[ "$(wc -l <"$tmp/const.csv")" = 6 ] && ok || fail "predict --input-const: $(wc -l <"$tmp/const.csv") lines, expected 6"

check "wrong x0" "--x0 1: expected 2 values" -- "$mfdc" predict "$tmp/true.json" --x0 1 --input-const 0 --t-end 1 --out "$tmp/none"
check "no input given" "give --input LOG.csv or --input-const U" -- "$mfdc" predict "$tmp/true.json" --x0 1,0 --t-end 1 \
  --out "$tmp/none"
jq '.coefficients.x1.x1 = 50' "$tmp/true.json" >"$tmp/unstable.json"
check "diverging model" "diverges" -- "$mfdc" predict "$tmp/unstable.json" --x0 1,0 --input-const 0 --t-end 100 --out "$tmp/none"

# Free-form fit fields of another type than identify writes (a hand-edited model) are shown as
# absent, not refused with the JSON library's text ("type must be boolean") after half the output.
jq '.fit.roles = {"time": 5, "guessed": "yes"} | .fit.standard_errors = {"x1": {"x1": 0.1}} | .fit.standard_errors_kind = 3' \
  "$tmp/true.json" >"$tmp/odd_fit.json"
if "$mfdc" show "$tmp/odd_fit.json" >"$tmp/show" 2>"$tmp/err" && grep -q "^dx1/dt = " "$tmp/show" && grep -q "^time column: (none)$" "$tmp/show" \
  && grep -q "^standard errors (least squares):" "$tmp/show" && [ ! -s "$tmp/err" ]; then ok; else fail "show odd fit: $(cat "$tmp/err")"; fi

# Names and fit fields are the file's text: show prints control bytes as \xNN, so a model cannot
# move the cursor or recolour the terminal, and every line is printable.
jq '.fit.warnings = ["bad\u001b[31m red"] | .fit.note = "a\u0007b"' "$tmp/true.json" >"$tmp/escape.json"
if "$mfdc" show "$tmp/escape.json" >"$tmp/show" 2>"$tmp/err" && grep -qF 'warning: bad\x1b[31m red' "$tmp/show" \
  && grep -qF 'a\x07b' "$tmp/show" && ! LC_ALL=C grep -q '[[:cntrl:]]' "$tmp/show"; then ok; else fail "show escapes: $(cat -v "$tmp/show")"; fi

echo "$pass passed, $fails failed"
[ "$fails" -eq 0 ]
