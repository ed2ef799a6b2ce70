#!/usr/bin/env bash
# CLI tests of the roles identify takes a log's columns in and of the warnings it gives: roles
# printed when guessed and recorded in the model (validate then needs no --time), an input named
# force guessed or given with --inputs, an input no term uses, a library without the inputs, a zero
# model (batch status `warning`), a column left out; and the same model at any units.
set -u
mfdc="$1"
root="$2"
source "$(dirname "$0")/cli_checks.bash"

# Two oscillators, the input called force: osc drives x1, idle has no input term (B = 0).
cat >"$tmp/scenario.json" <<'EOF'
{"format": "mfdc-scenario/1", "sample_time": 1e-3, "duration": 10, "states": ["x1", "x2"], "inputs": ["force"],
 "inputs_schedule": [{"type": "random", "t_start": 0, "t_end": 10, "hold": 0.25, "amplitude": 1.0, "seed": 11}],
 "agents": [{"name": "osc", "model": "linear", "A": [[-0.1, 2], [-2, -0.1]], "B": [[1], [0]], "x0": [1.0, 0.0]},
            {"name": "idle", "model": "linear", "A": [[-0.1, 2], [-2, -0.1]], "B": [[0], [0]], "x0": [1.0, 0.0]}]}
EOF
"$mfdc" simulate --scenario "$tmp/scenario.json" --out "$tmp/logs" >/dev/null || { echo "FAIL simulate"; exit 1; }
log="$tmp/logs/osc.csv"
head -1 "$log" | grep -qx 't,x1,x2,force' && ok || fail "log header: $(head -1 "$log")"

# Guessed: force is an input by its name; the roles are printed and recorded.
"$mfdc" identify "$log" --out "$tmp/guessed.json" >"$tmp/out" 2>"$tmp/err" || fail "identify guessed: $(cat "$tmp/err")"
grep -qF "roles: time 't', states [x1, x2], inputs [force] (guessed" "$tmp/err" && ok || { fail "roles note"; cat "$tmp/err"; }
grep -qF "threshold auto: 24 thresholds" "$tmp/err" && ok || { fail "threshold note"; cat "$tmp/err"; }
grep -q "warning" "$tmp/err" && { fail "clean log warned"; cat "$tmp/err"; } || ok
[ "$(jq -c '[.inputs, .fit.roles.time, .fit.roles.guessed, .fit.warnings, .fit.threshold_path]' "$tmp/guessed.json")" = '[["force"],"t",true,[],24]' ] &&
  ok || fail "guessed model: $(jq -c '[.inputs, .fit.roles, .fit.warnings]' "$tmp/guessed.json")"
# The truth, dx1/dt = -0.1 x1 + 2 x2 + force, dx2/dt = -2 x1 - 0.1 x2, and nothing else.
jq -e '.coefficients | (.x1 | keys) == ["force", "x1", "x2"] and (.x2 | keys) == ["x1", "x2"] and
       ((.x1.force - 1) | fabs) < 1e-5 and ((.x1.x1 + 0.1) | fabs) < 1e-5' "$tmp/guessed.json" >/dev/null &&
  ok || fail "guessed model coefficients: $(jq -c .coefficients "$tmp/guessed.json")"

# Given: an input whose name says nothing, named with --inputs.
sed '1s/force/push/' "$log" >"$tmp/push.csv"
"$mfdc" identify "$tmp/push.csv" --inputs push --out "$tmp/push.json" >/dev/null 2>"$tmp/err" || fail "identify --inputs push"
[ "$(jq -c '[.inputs, (.coefficients.x1 | keys)]' "$tmp/push.json")" = '[["push"],["push","x1","x2"]]' ] && ok ||
  fail "--inputs push: $(jq -c '[.inputs, .coefficients]' "$tmp/push.json")"
grep -qF "states are the other columns" "$tmp/err" && ok || { fail "--inputs push: states guess note"; cat "$tmp/err"; }

# --states without --inputs on a log with a column neither names: left out, said out loud.
awk -F, 'BEGIN { OFS = "," } NR == 1 { print $0, "extra"; next } { print $0, NR % 7 }' "$log" >"$tmp/extra.csv"
"$mfdc" identify "$tmp/extra.csv" --states x1,x2 --out "$tmp/extra.json" >/dev/null 2>"$tmp/err" || fail "identify extra"
grep -qF "warning: $tmp/extra.csv: column [extra] left out" "$tmp/err" && ok || { fail "left-out column"; cat "$tmp/err"; }
jq -e '.fit.warnings | any(test("left out"))' "$tmp/extra.json" >/dev/null && ok || fail "left-out warning in the model"

# An input no term uses.
"$mfdc" identify "$tmp/logs/idle.csv" --out "$tmp/idle.json" >/dev/null 2>"$tmp/err" || fail "identify idle"
grep -qF "input 'force' enters no equation" "$tmp/err" && ok || { fail "unused input"; cat "$tmp/err"; }
# A library without the inputs.
"$mfdc" identify "$log" --library poly:2 --out "$tmp/poly.json" >/dev/null 2>"$tmp/err" || fail "identify poly:2"
grep -qF "library 'poly:2' has no term in the inputs [force]" "$tmp/err" && ok || { fail "inputless library"; cat "$tmp/err"; }
# A zero model: exit 0, but a warning, in the model too, and show prints it.
"$mfdc" identify "$log" --threshold 1e6 --out "$tmp/zero.json" >/dev/null 2>"$tmp/err" || fail "identify zero"
grep -qF "the model has no active term" "$tmp/err" && ok || { fail "zero model"; cat "$tmp/err"; }
"$mfdc" show "$tmp/zero.json" >"$tmp/show" || fail "show zero"
grep -q "^warning: the model has no active term" "$tmp/show" && ok || { fail "show: warnings"; cat "$tmp/show"; }
grep -q "^time column: t (roles guessed" "$tmp/show" && ok || { fail "show: time column"; cat "$tmp/show"; }
# A fixed threshold that drops a true term: the residual says a term is missing.
"$mfdc" identify "$log" --threshold 0.3 --out "$tmp/high.json" >/dev/null 2>"$tmp/err" || fail "identify high"
grep -qF "a term is likely missing" "$tmp/err" && ok || { fail "missing term"; cat "$tmp/err"; }

# batch: the zero-model options give every log the status warning, counted.
mkdir -p "$tmp/blogs" && cp "$log" "$tmp/logs/idle.csv" "$tmp/blogs/"
"$mfdc" batch "$tmp/blogs" --jobs 1 --out "$tmp/bmodels" >"$tmp/bout" 2>/dev/null || fail "batch: exit code"
grep -q "^2 logs: 1 ok, 1 warning, 0 skipped, 0 failed" "$tmp/bout" && ok || { fail "batch counts"; cat "$tmp/bout"; }
[ "$(field "$tmp/bmodels/summary.csv" "$tmp/blogs/idle.csv" 2)" = warning ] && ok || { fail "batch: idle status"; cat "$tmp/bmodels/summary.csv"; }
field "$tmp/bmodels/summary.csv" "$tmp/blogs/idle.csv" 7 | grep -qF "input 'force' enters no equation" && ok ||
  { fail "batch: idle message"; cat "$tmp/bmodels/summary.csv"; }
[ "$(field "$tmp/bmodels/summary.csv" "$tmp/blogs/osc.csv" 2)" = ok ] && ok || { fail "batch: osc status"; cat "$tmp/bmodels/summary.csv"; }

# validate without --time: the model records its log's time column, whatever its name.
sed '1s/^t,/Zeit,/' "$log" >"$tmp/zeit.csv"
"$mfdc" identify "$tmp/zeit.csv" --time Zeit --out "$tmp/zeit.json" >/dev/null 2>&1 || fail "identify --time Zeit"
[ "$(jq -r .fit.roles.time "$tmp/zeit.json")" = Zeit ] && ok || fail "roles.time Zeit"
"$mfdc" validate "$tmp/zeit.json" "$tmp/zeit.csv" >"$tmp/val" 2>"$tmp/err" && ok || { fail "validate without --time (Zeit)"; cat "$tmp/err"; }
sed '1s/^t,/time,/' "$log" >"$tmp/time.csv"
"$mfdc" identify "$tmp/time.csv" --out "$tmp/time.json" >/dev/null 2>&1 || fail "identify time"
[ "$(jq -r .fit.roles.time "$tmp/time.json")" = time ] && ok || fail "roles.time time"
"$mfdc" validate "$tmp/time.json" "$tmp/time.csv" >"$tmp/val" 2>"$tmp/err" && grep -q "^x1: rmse" "$tmp/val" && ok ||
  { fail "validate without --time (time)"; cat "$tmp/err"; }

# The same dynamics at any units: every state and input times 1e8 or 1e-8 gives the same pattern
# and coefficients (relative 1e-6).
for scale in 1e8 1e-8; do
  awk -F, -v s="$scale" 'BEGIN { OFS = "," } NR == 1 { print; next } { for (i = 2; i <= NF; i++) $i = sprintf("%.17g", $i * s); print }' \
    "$log" >"$tmp/scaled.csv"
  "$mfdc" identify "$tmp/scaled.csv" --out "$tmp/scaled.json" >/dev/null 2>"$tmp/err" || { fail "identify x$scale"; cat "$tmp/err"; continue; }
  jq -e --slurpfile ref "$tmp/guessed.json" '.coefficients as $c | $ref[0].coefficients as $r |
      ([$c[] | keys] == [$r[] | keys]) and
      ([$r | to_entries[] | .key as $eq | .value | to_entries[] | ((($c[$eq][.key] - .value) / .value) | fabs)] | max < 1e-6)' \
    "$tmp/scaled.json" >/dev/null && ok || fail "x$scale: $(jq -c .coefficients "$tmp/scaled.json") vs $(jq -c .coefficients "$tmp/guessed.json")"
  grep -q "warning" "$tmp/err" && { fail "x$scale warned"; cat "$tmp/err"; } || ok
done

check "threshold word" "--threshold abc: expected auto or a number >= 0" -- "$mfdc" identify "$log" --threshold abc --out "$tmp/none/m.json"

echo "roles_cli: $pass passed, $fails failed"
[ "$fails" -eq 0 ]
