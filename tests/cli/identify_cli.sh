#!/usr/bin/env bash
# CLI tests of simulate, identify and validate: a good run end to end, and every bad input refused
# with exit code 1, a one-line message naming file:line:column (or the option), and no output file.
set -u
mfdc="$1"
root="$2"
source "$root/tests/cli/cli_checks.bash"
check_output="$tmp/model.json"

cat >"$tmp/scenario.json" <<'JSON'
{"format": "mfdc-scenario/1", "sample_time": 1e-3, "duration": 20,
 "inputs_schedule": [{"type": "random", "t_start": 0, "t_end": 10, "hold": 0.25, "amplitude": 1, "seed": 4},
                     {"type": "sinusoid", "t_start": 10, "t_end": 20, "amplitude": 1, "frequency": 0.3}],
 "agents": [{"name": "osc", "model": "linear", "A": [[-0.1, 2], [-2, -0.1]], "B": [[1], [0]], "x0": [1, 0]}]}
JSON
"$mfdc" simulate --scenario "$tmp/scenario.json" --out "$tmp/logs" >/dev/null || { echo "FAIL simulate"; exit 1; }
head -1 "$tmp/logs/osc.csv" | grep -qx 't,x1,x2,u' || { echo "FAIL header"; fails=$((fails + 1)); }
log="$tmp/logs/osc.csv"

# A good identification: equations on stdout, the model written, coefficients close to the truth.
if "$mfdc" identify "$log" --t-end 10 --out "$tmp/good.json" >"$tmp/out" 2>"$tmp/err"; then
  grep -Eq "^dx1/dt = -0.(1|0999[0-9]*) x1 \+ (2|1.999[0-9]*) x2 \+ (1|0.999[0-9]*) u$" "$tmp/out" || { echo "FAIL identify equations:"; cat "$tmp/out"; fails=$((fails + 1)); }
  grep -q '"format": "mfdc-model/1"' "$tmp/good.json" || { echo "FAIL model format"; fails=$((fails + 1)); }
  pass=$((pass + 1))
else
  echo "FAIL identify:"; cat "$tmp/err"; fails=$((fails + 1))
fi
# Validation on the whole log, including the sinusoid the model never saw.
if "$mfdc" validate "$tmp/good.json" "$log" >"$tmp/out" 2>"$tmp/err"; then
  awk '/rmse/ { if ($3 + 0 > 1e-4) bad = 1 } END { exit bad }' "$tmp/out" || { echo "FAIL validate rmse:"; cat "$tmp/out"; fails=$((fails + 1)); }
  pass=$((pass + 1))
else
  echo "FAIL validate:"; cat "$tmp/err"; fails=$((fails + 1))
fi
# A time column named Time is found by its name, and said so.
sed '1s/^t,/Time,/' "$log" >"$tmp/Time.csv"
if "$mfdc" identify "$tmp/Time.csv" --states x1,x2 --t-end 10 --out "$tmp/time_named.json" >/dev/null 2>"$tmp/err" &&
  grep -q "time column 'Time', found by its name" "$tmp/err"; then
  pass=$((pass + 1))
else
  echo "FAIL a time column named Time:"; cat "$tmp/err"; fails=$((fails + 1))
fi
# Columns in another order, CRLF line ends and spaces after separators give the same model.
awk -F, 'BEGIN { OFS = ", " } { print $4, $3, $1, $2 "\r" }' "$log" >"$tmp/reordered.csv"
"$mfdc" identify "$tmp/reordered.csv" --states x1,x2 --t-end 10 --out "$tmp/reordered.json" >/dev/null 2>"$tmp/err" || { echo "FAIL reordered:"; cat "$tmp/err"; fails=$((fails + 1)); }
# (The models record their own log's size and time, options.made_from: left out of the comparison.)
if ! cmp -s <(jq 'del(.options.made_from)' "$tmp/good.json" | grep -v seconds) <(jq 'del(.options.made_from)' "$tmp/reordered.json" | grep -v seconds); then
  echo "FAIL reordered log gives another model"; diff "$tmp/good.json" "$tmp/reordered.json" | head; fails=$((fails + 1))
else
  pass=$((pass + 1))
fi

# Noisy log: the methods for noise agree with the truth far better than plain STLSQ on SG 11.
jq '.noise = {"std": 0.01, "seed": 3}' "$tmp/scenario.json" >"$tmp/noisy.json"
"$mfdc" simulate --scenario "$tmp/noisy.json" --out "$tmp/noisy" >/dev/null || { echo "FAIL simulate noisy"; exit 1; }
# Largest |coefficient - truth| over the model's terms and the true ones (A = [-0.1 2; -2 -0.1], B = [1 0]).
max_error() {
  jq -r '.coefficients as $c
    | {"x1": {"x1": -0.1, "x2": 2, "u": 1}, "x2": {"x1": -2, "x2": -0.1}} as $t
    | [$t | keys[] as $k | ((($t[$k] | keys) + ($c[$k] // {} | keys)) | unique[]) as $term
       | (($t[$k][$term] // 0) - ($c[$k][$term] // 0)) | fabs] | max' "$1"
}
run_method() {  # run_method NAME BOUND identify-options... : max error below BOUND, exact pattern
  local name="$1" bound="$2"
  shift 2
  if ! "$mfdc" identify "$tmp/noisy/osc.csv" --t-end 10 "$@" --out "$tmp/$name.json" >"$tmp/out" 2>"$tmp/err"; then
    echo "FAIL $name:"; cat "$tmp/err"; fails=$((fails + 1)); return
  fi
  local e terms
  e=$(max_error "$tmp/$name.json")
  terms=$(jq '[.coefficients[] | keys[]] | length' "$tmp/$name.json")
  if awk -v e="$e" -v b="$bound" 'BEGIN { exit !(e < b) }' && [ "$terms" -eq 5 ]; then
    pass=$((pass + 1))
  else
    echo "FAIL $name: max error $e (bound $bound), $terms terms (expected 5)"; cat "$tmp/out"; fails=$((fails + 1))
  fi
}
run_method weak 2e-3 --formulation weak
run_method refine 2e-3 --refine trajectory --refine-segment 2000
run_method auto-sg 2e-2
run_method lasso-path 5e-2 --optimizer adaptive-lasso --alpha-path 20
run_method ensemble 2e-2 --ensemble --ensemble-replicates 40
# The refinement records its status, the noise it sees and output-error standard errors.
jq -e '.fit.refinement.status == "converged" and (.fit.refinement.noise_std > 0.009 and .fit.refinement.noise_std < 0.011)
       and .fit.standard_errors_kind == "output-error" and (.fit.standard_errors.x1.x2 > 0)' "$tmp/refine.json" >/dev/null \
  && pass=$((pass + 1)) || { echo "FAIL refine record:"; jq .fit "$tmp/refine.json"; fails=$((fails + 1)); }
# The path records each alpha with its BIC; the ensemble each term's inclusion probability.
jq -e '(.fit.alpha_path | length) == 20 and (.fit.alpha_path[0].active_terms == 0) and (.fit.alpha | type) == "number"' \
  "$tmp/lasso-path.json" >/dev/null && pass=$((pass + 1)) || { echo "FAIL path record"; fails=$((fails + 1)); }
jq -e '.fit.ensemble.inclusion_probability.x1.x2 == 1 and .fit.ensemble.replicates_ok == 40' "$tmp/ensemble.json" >/dev/null \
  && pass=$((pass + 1)) || { echo "FAIL ensemble record:"; jq .fit.ensemble "$tmp/ensemble.json"; fails=$((fails + 1)); }
# The automatic Savitzky-Golay choice is printed and recorded.
"$mfdc" identify "$tmp/noisy/osc.csv" --t-end 10 --out "$tmp/auto.json" | grep -q "^# Savitzky-Golay by GCV: window" \
  && jq -e '.options.sg_automatic == true and .options.sg_window > 11' "$tmp/auto.json" >/dev/null \
  && pass=$((pass + 1)) || { echo "FAIL auto SG not printed or recorded"; fails=$((fails + 1)); }

# Bad logs.
head -200 "$log" >"$tmp/short.csv"
cp "$tmp/short.csv" "$tmp/ragged.csv"; sed -i '17s/$/,3.5/' "$tmp/ragged.csv"
check ragged "ragged.csv:17:" -- "$mfdc" identify "$tmp/ragged.csv" --out "$tmp/model.json"
cp "$tmp/short.csv" "$tmp/token.csv"; sed -i '23s/^\([^,]*\),[^,]*,/\1,abc,/' "$tmp/token.csv"
check token "token.csv:23:" -- "$mfdc" identify "$tmp/token.csv" --out "$tmp/model.json"
grep -q "expected a number in column 'x1', found 'abc'" "$tmp/err" || { echo "FAIL token message"; cat "$tmp/err"; fails=$((fails + 1)); }
cp "$tmp/short.csv" "$tmp/nan.csv"; sed -i '30s/^\([^,]*\),[^,]*,/\1,nan,/' "$tmp/nan.csv"
check nan "nan.csv:30:" -- "$mfdc" identify "$tmp/nan.csv" --out "$tmp/model.json"
cp "$tmp/short.csv" "$tmp/inf.csv"; sed -i '31s/,[^,]*$/,-inf/' "$tmp/inf.csv"
check inf "inf.csv:31:" -- "$mfdc" identify "$tmp/inf.csv" --out "$tmp/model.json"
awk -F, 'NR == 41 { t = $1 } NR == 42 { $1 = t } { print }' OFS=, "$tmp/short.csv" >"$tmp/time.csv"
check time-not-increasing "time.csv:42:1" -- "$mfdc" identify "$tmp/time.csv" --out "$tmp/model.json"
awk -F, 'NR != 60' OFS=, "$tmp/short.csv" >"$tmp/gap.csv"
# A dropped sample is jitter for identify in memory (tests/cli/reallogs_cli.sh), a refusal in blocks.
check non-uniform-step "gap.csv:60:1" -- "$mfdc" identify "$tmp/gap.csv" --stream --out "$tmp/model.json"
check missing-column "no column 'x9'" -- "$mfdc" identify "$tmp/short.csv" --states x1,x9 --out "$tmp/model.json"
check missing-time "time" -- "$mfdc" identify "$tmp/short.csv" --time time --out "$tmp/model.json"
: >"$tmp/empty.csv"
check empty "empty.csv" -- "$mfdc" identify "$tmp/empty.csv" --out "$tmp/model.json"
head -1 "$log" >"$tmp/header.csv"
check header-only "header.csv" -- "$mfdc" identify "$tmp/header.csv" --out "$tmp/model.json"
head -8 "$log" >"$tmp/few.csv"
check too-few-samples "fewer than the 11 the filter needs" -- "$mfdc" identify "$tmp/few.csv" --sg-window 11 --out "$tmp/model.json"
check too-few-samples-auto "only 7 usable samples for 13 library terms" -- "$mfdc" identify "$tmp/few.csv" --out "$tmp/model.json"
check no-file "missing.csv" -- "$mfdc" identify "$tmp/missing.csv" --out "$tmp/model.json"
# Numerical trouble is reported, not solved: a constant input is collinear with the constant term.
awk -F, 'BEGIN { OFS = "," } NR == 1 { print; next } { $4 = 0.5; print }' "$log" >"$tmp/constant.csv"
check rank-deficient "rank deficient" -- "$mfdc" identify "$tmp/constant.csv" --out "$tmp/model.json"
# Bad options name the option and the value.
check sg-window "--sg-window 10: expected" -- "$mfdc" identify "$log" --sg-window 10 --out "$tmp/model.json"
check sg-order "--sg-order 11" -- "$mfdc" identify "$log" --sg-window 11 --sg-order 11 --out "$tmp/model.json"
check sg-order-alone "--sg-order 2: give --sg-window too" -- "$mfdc" identify "$log" --sg-order 2 --out "$tmp/model.json"
check sg-window-word "--sg-window wide: expected auto or an integer" -- "$mfdc" identify "$log" --sg-window wide --out "$tmp/model.json"
check optimizer "--optimizer ridge: expected one of stlsq, lasso" -- "$mfdc" identify "$log" --optimizer ridge --out "$tmp/model.json"
check alpha "--alpha -1: expected >= 0" -- "$mfdc" identify "$log" --optimizer lasso --alpha -1 --out "$tmp/model.json"
check l1-ratio "--l1-ratio 1.5: expected a number in [0, 1]" -- "$mfdc" identify "$log" --optimizer elastic-net --l1-ratio 1.5 --out "$tmp/model.json"
check alpha-path "--alpha-path 1: expected 0 (off) or >= 2" -- "$mfdc" identify "$log" --optimizer lasso --alpha-path 1 --out "$tmp/model.json"
check alpha-path-stlsq "alpha-path needs a penalized --optimizer" -- "$mfdc" identify "$log" --alpha-path 10 --out "$tmp/model.json"
check formulation "--formulation integral: expected auto, strong or weak" -- "$mfdc" identify "$log" --formulation integral --out "$tmp/model.json"
check weak-window "--weak-window 3: expected" -- "$mfdc" identify "$log" --formulation weak --weak-window 3 --out "$tmp/model.json"
check refine "--refine simulation: expected none or trajectory" -- "$mfdc" identify "$log" --refine simulation --out "$tmp/model.json"
check ensemble "--ensemble-replicates 0: expected" -- "$mfdc" identify "$log" --ensemble --ensemble-replicates 0 --out "$tmp/model.json"
check stream-refine "--refine trajectory needs the log in memory" -- "$mfdc" identify "$log" --stream --refine trajectory --out "$tmp/model.json"
check backend "--backend lapack" -- "$mfdc" identify "$log" --backend lapack --out "$tmp/model.json"
check library "'cubic' is unknown" -- "$mfdc" identify "$log" --library cubic --out "$tmp/model.json"
check threshold "--threshold -1" -- "$mfdc" identify "$log" --threshold -1 --out "$tmp/model.json"
check derivative "--derivative fd" -- "$mfdc" identify "$log" --derivative fd --out "$tmp/model.json"
check target "--target states" -- "$mfdc" identify "$log" --target states --out "$tmp/model.json"
check no-out "--out" -- "$mfdc" identify "$log"
# A model file that does not parse.
echo '{"format": "mfdc-model/1", "states": ["x1"]' >"$tmp/broken.json"
check broken-model "broken.json:2:1: not valid JSON: syntax error" -- "$mfdc" validate "$tmp/broken.json" "$log"

echo "$pass passed, $fails failed"
[ "$fails" -eq 0 ]
