#!/usr/bin/env bash
# CLI tests of real loggers' logs: CSV dialects (comments, ';' and tabs, quoted names, units),
# jittered and gapped time stamps, several logs of one agent (identify A B, batch subfolders),
# each against the model of the plain uniform log, and their refusals.
set -u
mfdc="$1"
source "$(dirname "$0")/cli_checks.bash"

cat >"$tmp/scenario.json" <<'JSON'
{"format": "mfdc-scenario/1", "sample_time": 1e-3, "duration": 10,
 "inputs_schedule": [{"type": "random", "t_start": 0, "t_end": 10, "hold": 0.25, "amplitude": 1, "seed": 4}],
 "agents": [{"name": "osc", "model": "linear", "A": [[-0.1, 2], [-2, -0.1]], "B": [[1], [0]], "x0": [1, 0]}]}
JSON
"$mfdc" simulate --scenario "$tmp/scenario.json" --out "$tmp/fine" >/dev/null || { echo "FAIL simulate"; exit 1; }
fine="$tmp/fine/osc.csv"
# Every 10th sample: h = 0.01 s, uniform; the same times moved by -2 .. +2 fine samples (jitter
# up to 20 % of the step). The input switches every 0.25 s; the samples there keep their time, as
# a controller logs the tick at which it applies a new input.
awk 'NR == 1 || (NR - 2) % 10 == 0' "$fine" >"$tmp/uniform.csv"
awk 'NR == 1 { print; next } { row[NR] = $0 } END { for (k = 0; 10 * k + 2 <= NR; ++k) { r = 10 * k + 2 + (k % 25 == 0 ? 0 : (k * 7) % 5 - 2); if (r <= NR) print row[r] } }' \
  "$fine" >"$tmp/jittered.csv"
opts=(--sg-window 11 --sg-order 3)
"$mfdc" identify "$tmp/uniform.csv" "${opts[@]}" --out "$tmp/uniform.json" >"$tmp/uniform.out" 2>&1 || { fail "identify uniform"; cat "$tmp/uniform.out"; }

# The largest validation rmse of a model on the uniform log.
rmse() { "$mfdc" validate "$1" "$tmp/uniform.csv" | awk '/rmse/ { if ($3 + 0 > m) m = $3 + 0 } END { print m + 0 }'; }
below() { awk -v a="$1" -v b="$2" 'BEGIN { exit !(a < b) }'; }
base=$(rmse "$tmp/uniform.json")
below "$base" 1e-3 && ok || fail "uniform model: validation rmse $base"

# Dialect: comment lines, ';', quoted names with units. The same numbers, so the same equations.
{ echo "# logger: test rig 2"; echo "# rate: 100 Hz"; echo '"t [s]";"x1 [m]";x2 (m/s);u'; tail -n +2 "$tmp/uniform.csv" | tr ',' ';'; } >"$tmp/dialect.csv"
if "$mfdc" identify "$tmp/dialect.csv" --states x1,x2 "${opts[@]}" --out "$tmp/dialect.json" >"$tmp/dialect.out" 2>"$tmp/err"; then
  diff <(grep '^d' "$tmp/uniform.out") <(grep '^d' "$tmp/dialect.out") >/dev/null && ok || { fail "dialect equations differ"; cat "$tmp/dialect.out"; }
  grep -q '"units"' "$tmp/dialect.json" && grep -q '"x1": "m"' "$tmp/dialect.json" && grep -q '"x2": "m/s"' "$tmp/dialect.json" &&
    ok || fail "dialect: units not recorded in the model"
else
  fail "identify dialect:"; cat "$tmp/err"
fi
# Tab-separated, same result.
{ echo "t	x1	x2	u"; tail -n +2 "$tmp/uniform.csv" | tr ',' '\t'; } >"$tmp/tabs.csv"
"$mfdc" identify "$tmp/tabs.csv" "${opts[@]}" --out "$tmp/tabs.json" >"$tmp/tabs.out" 2>&1 &&
  diff <(grep '^d' "$tmp/uniform.out") <(grep '^d' "$tmp/tabs.out") >/dev/null && ok || { fail "tabs"; cat "$tmp/tabs.out"; }

# Jitter: resampled onto the median step; the model validates on the uniform log as well as the
# uniform log's own (within 2x: the cubic's error, ~1e-9, is far below the filter's).
if "$mfdc" identify "$tmp/jittered.csv" "${opts[@]}" --out "$tmp/jittered.json" >"$tmp/out" 2>"$tmp/err"; then
  grep -q "1 jittered stretch" "$tmp/out" && ok || { fail "jitter not reported"; cat "$tmp/out"; }
  grep -q '"resampled_stretches": 1' "$tmp/jittered.json" && ok || fail "jitter not recorded"
  e=$(rmse "$tmp/jittered.json")
  below "$e" "$(awk -v b="$base" 'BEGIN { print 2 * b + 1e-6 }')" && ok || fail "jittered model: rmse $e vs uniform $base"
else
  fail "identify jittered:"; cat "$tmp/err"
fi
# ... but not in blocks, where the refusal says what to do.
check stream-jitter "jittered.csv:3:1: expected a uniform time step" -- "$mfdc" identify "$tmp/jittered.csv" --stream --out "$tmp/none"
grep -q "resampled when the log is read whole" "$tmp/err" && ok || fail "stream-jitter: no hint"

# A gap (0.3 s of samples lost): a segment break, the model as good.
awk 'NR < 300 || NR > 330' "$tmp/uniform.csv" >"$tmp/gapped.csv"
if "$mfdc" identify "$tmp/gapped.csv" "${opts[@]}" --out "$tmp/gapped.json" >"$tmp/out" 2>"$tmp/err"; then
  grep -q "1 gap in the time" "$tmp/out" && ok || { fail "gap not reported"; cat "$tmp/out"; }
  e=$(rmse "$tmp/gapped.json")
  below "$e" "$(awk -v b="$base" 'BEGIN { print 2 * b + 1e-6 }')" && ok || fail "gapped model: rmse $e vs uniform $base"
else
  fail "identify gapped:"; cat "$tmp/err"
fi

# validate reads jitter and gaps as identify does: the uniform log's model scores on them as on
# the uniform log (within 2x).
for variant in jittered gapped; do
  if "$mfdc" validate "$tmp/uniform.json" "$tmp/$variant.csv" >"$tmp/out" 2>"$tmp/err"; then
    grep -q "each stretch simulated from its first sample" "$tmp/out" && ok || { fail "validate $variant: no note"; cat "$tmp/out"; }
    e=$(awk '/rmse/ { if ($3 + 0 > m) m = $3 + 0 } END { print m + 0 }' "$tmp/out")
    below "$e" "$(awk -v b="$base" 'BEGIN { print 2 * b + 1e-6 }')" && ok || fail "validate $variant: rmse $e vs uniform $base"
  else
    fail "validate $variant:"; cat "$tmp/err"
  fi
done

# Several logs of one agent: the two halves of the log give the model of the whole.
head -501 "$tmp/uniform.csv" >"$tmp/A.csv"
{ head -1 "$tmp/uniform.csv"; tail -n +502 "$tmp/uniform.csv"; } >"$tmp/B.csv"
if "$mfdc" identify "$tmp/A.csv" "$tmp/B.csv" "${opts[@]}" --out "$tmp/AB.json" >"$tmp/out" 2>"$tmp/err"; then
  grep -q "2 logs" "$tmp/out" && ok || { fail "logs not reported"; cat "$tmp/out"; }
  grep -q '"logs": 2' "$tmp/AB.json" && grep -q '"logs_digest"' "$tmp/AB.json" && ok || fail "logs not recorded"
  e=$(rmse "$tmp/AB.json")
  below "$e" "$(awk -v b="$base" 'BEGIN { print 2 * b + 1e-6 }')" && ok || fail "two-log model: rmse $e vs uniform $base"
else
  fail "identify A B:"; cat "$tmp/err"
fi

# Refusals, each naming file:line:column or the option.
cut -d, -f1-3 "$tmp/B.csv" >"$tmp/B_no_u.csv"
check logs-columns "B_no_u.csv: no column 'u', which" -- "$mfdc" identify "$tmp/A.csv" "$tmp/B_no_u.csv" --out "$tmp/none"
# ... and read in blocks: the same equations and time record as in memory, and the same refusal.
if "$mfdc" identify "$tmp/A.csv" "$tmp/B.csv" "${opts[@]}" --stream --block-size 4K --out "$tmp/AB_stream.json" >"$tmp/out" 2>"$tmp/err"; then
  grep -q "read in blocks: 2 logs" "$tmp/out" && ok || { fail "stream: logs not reported"; cat "$tmp/out"; }
  [[ $(jq -c .fit.time "$tmp/AB_stream.json") == $(jq -c .fit.time "$tmp/AB.json") ]] && ok || fail "stream: time record differs"
  e=$(rmse "$tmp/AB_stream.json")
  below "$e" "$(awk -v b="$base" 'BEGIN { print 2 * b + 1e-6 }')" && ok || fail "two logs in blocks: rmse $e vs uniform $base"
else
  fail "identify A B --stream:"; cat "$tmp/err"
fi
check stream-logs-columns "B_no_u.csv: no column 'u', which" -- "$mfdc" identify "$tmp/A.csv" "$tmp/B_no_u.csv" --stream --out "$tmp/none"
{ head -3 "$tmp/dialect.csv"; sed -n '4,20p' "$tmp/dialect.csv"; echo "# paused"; sed -n '21,200p' "$tmp/dialect.csv"; } >"$tmp/comment_inside.csv"
# A note among the rows is skipped: the same equations as without it.
head -200 "$tmp/dialect.csv" >"$tmp/no_comment_inside.csv"
if "$mfdc" identify "$tmp/comment_inside.csv" --states x1,x2 "${opts[@]}" --out "$tmp/comment_inside.json" >"$tmp/ci.out" 2>"$tmp/err" &&
  "$mfdc" identify "$tmp/no_comment_inside.csv" --states x1,x2 "${opts[@]}" --out "$tmp/no_comment_inside.json" >"$tmp/nci.out" 2>&1; then
  diff <(grep '^d' "$tmp/ci.out") <(grep '^d' "$tmp/nci.out") >/dev/null && ok || { fail "comment-inside: equations differ"; cat "$tmp/ci.out" "$tmp/nci.out"; }
else
  fail "comment-inside:"; cat "$tmp/err"
fi
# ... and a bad row after it is named by its line in the file.
sed '25s/^\([^;]*\);[^;]*;/\1;abc;/' "$tmp/comment_inside.csv" >"$tmp/comment_bad.csv"
check comment-then-bad-row "comment_bad.csv:25:" -- "$mfdc" identify "$tmp/comment_bad.csv" --out "$tmp/none"
awk -F, 'NR == 40 { $1 = $1 - 0.007 } { print }' OFS=, "$tmp/uniform.csv" >"$tmp/short_step.csv"
check short-step "short_step.csv:40:1: expected steps within a factor of 2" -- "$mfdc" identify "$tmp/short_step.csv" --out "$tmp/none"
grep -q -- "--time names another" "$tmp/err" && ok || fail "short-step: no --time hint"
sed '3s/"x1 \[m\]"/"x1 [m]/' "$tmp/dialect.csv" >"$tmp/unclosed.csv"
check unclosed-quote "unclosed.csv:3:" -- "$mfdc" identify "$tmp/unclosed.csv" --out "$tmp/none"
# The refinement simulates each log on its own and gives back the model of the whole.
if "$mfdc" identify "$tmp/A.csv" "$tmp/B.csv" --refine trajectory --out "$tmp/AB_refined.json" >"$tmp/out" 2>"$tmp/err"; then
  e=$(rmse "$tmp/AB_refined.json")
  below "$e" "$(awk -v b="$base" 'BEGIN { print 2 * b + 1e-6 }')" && ok || fail "refined two-log model: rmse $e vs uniform $base"
else
  fail "identify A B --refine:"; cat "$tmp/err"
fi

# batch: a subfolder is one agent, its CSVs its experiments; a plain file beside it one log.
mkdir -p "$tmp/batch/rig.2"
cp "$tmp/A.csv" "$tmp/B.csv" "$tmp/batch/rig.2/"
cp "$tmp/uniform.csv" "$tmp/batch/single.csv"
touch -d "-10 seconds" "$tmp/batch/rig.2"/* "$tmp/batch/single.csv"
if "$mfdc" batch "$tmp/batch" "${opts[@]}" --out "$tmp/models" >"$tmp/out" 2>"$tmp/err"; then
  [ -f "$tmp/models/rig.2.json" ] && [ -f "$tmp/models/single.json" ] && ok || { fail "batch models"; ls "$tmp/models"; }
  grep -q '"logs": 2' "$tmp/models/rig.2.json" && ok || fail "batch: the agent's model does not record its 2 logs"
  diff <(grep -v '"seconds\|log_mtime_ns\|logs_digest' "$tmp/AB.json") <(grep -v '"seconds\|log_mtime_ns\|logs_digest' "$tmp/models/rig.2.json") >/dev/null &&
    ok || fail "batch: the agent's model differs from identify A B"
  "$mfdc" batch "$tmp/batch" "${opts[@]}" --out "$tmp/models" >"$tmp/out" 2>&1
  grep -q "0 ok, 0 warning, 2 skipped" "$tmp/out" && ok || { fail "batch re-run does not skip"; cat "$tmp/out"; }
  touch "$tmp/batch/rig.2/B.csv"
  "$mfdc" batch "$tmp/batch" "${opts[@]}" --out "$tmp/models" >"$tmp/out" 2>&1
  grep -q "1 ok, 0 warning, 1 skipped" "$tmp/out" && ok || { fail "batch: a changed experiment is not redone"; cat "$tmp/out"; }
else
  fail "batch:"; cat "$tmp/err"
fi

echo "reallogs_cli: $pass passed, $fails failed"
[ "$fails" -eq 0 ]
