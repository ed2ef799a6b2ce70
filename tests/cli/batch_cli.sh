#!/usr/bin/env bash
# CLI tests of batch: a folder of good and bad logs; the bad ones are recorded with their error
# and do not stop the good ones, whose models are byte-identical to single `mfdc identify` runs;
# a re-run skips what is up to date, --force redoes it; bad options are refused with one line.
set -u
mfdc="$1"
root="$2"
source "$(dirname "$0")/cli_checks.bash"

logs="$tmp/logs"
"$mfdc" simulate --scenario "$root/tests/data/small_scenario.json" --out "$logs" >/dev/null || { echo "FAIL simulate"; exit 1; }
good="osc1 osc2 osc3"
# Bad logs: a non-numeric cell, too few samples for the filter, a constant input (the library's
# '1' and 'u' columns are collinear), and a header-only file whose name needs CSV quoting.
cp "$logs/osc1.csv" "$logs/token.csv"; sed -i '23s/^\([^,]*\),[^,]*,/\1,abc,/' "$logs/token.csv"
head -8 "$logs/osc1.csv" >"$logs/few.csv"
awk -F, 'BEGIN { OFS = "," } NR == 1 { print; next } { $4 = 0.5; print }' "$logs/osc2.csv" >"$logs/constant.csv"
odd="$logs/bad,\"name\".csv"
head -1 "$logs/osc1.csv" >"$odd"
echo "not a log" >"$logs/notes.txt"  # not matched by the default --glob '*.csv'
# Logs clearly older than any model, whatever the file system's time resolution.
touch -d "-10 seconds" "$logs"/*

out="$tmp/models"
opts=(--t-end 10 --threshold 0.05 --no-normalize-columns)
"$mfdc" batch "$logs" "${opts[@]}" --jobs 2 --out "$out" >"$tmp/stdout" 2>"$tmp/err"
rc=$?
[ "$rc" -eq 1 ] && ok || fail "batch with bad logs: exit code $rc, expected 1"
grep -qx "mfdc: error: 4 of 7 logs failed (see $out/summary.csv)" "$tmp/err" && ok || { fail "batch: last message"; cat "$tmp/err"; }
# stderr is not a terminal: one progress line per log.
[ "$(grep -c '^\[[1-7]/7\] ' "$tmp/err")" -eq 7 ] && ok || { fail "batch: expected 7 progress lines"; cat "$tmp/err"; }
grep -q "^7 logs: 3 ok, 0 warning, 0 skipped, 4 failed" "$tmp/stdout" && ok || { fail "batch: stdout"; cat "$tmp/stdout"; }
summary="$out/summary.csv"
head -1 "$summary" | grep -qx 'log,status,active_terms,residual,validation_error,seconds,message' && ok || fail "summary header"
[ "$(wc -l <"$summary")" -eq 8 ] && ok || { fail "summary: expected 8 lines"; cat "$summary"; }
# The name with a comma and quotes is quoted, its quotes doubled.
grep -qF "\"$logs/bad,\"\"name\"\".csv\",failed,,,,"  "$summary" && ok || { fail "summary quoting"; cat "$summary"; }

for a in $good; do
  log="$logs/$a.csv"
  [ "$(field "$summary" "$log" 2)" = ok ] || { fail "$a: status"; continue; }
  # The three oscillators have full A and B = [1 0]^T: five true terms.
  [ "$(field "$summary" "$log" 3)" = 5 ] || fail "$a: active terms $(field "$summary" "$log" 3), expected 5"
  res=$(field "$summary" "$log" 4)
  awk -v r="$res" 'BEGIN { exit !(r > 0 && r < 1e-5) }' || fail "$a: residual '$res'"
  # The validation error is the largest rmse `mfdc validate` reports on the whole log.
  val=$(field "$summary" "$log" 5)
  want=$("$mfdc" validate "$out/$a.json" "$log" | awk '/rmse/ { if ($3 + 0 > m) m = $3 + 0 } END { print m }')
  awk -v v="$val" -v w="$want" 'BEGIN { d = v - w; if (d < 0) d = -d; exit !(w > 0 && d <= 1e-5 * w) }' ||
    fail "$a: validation error '$val', validate says '$want'"
  [ -z "$(field "$summary" "$log" 7)" ] || fail "$a: ok row with a message"
  # Byte for byte the model `mfdc identify` writes with the same options.
  "$mfdc" identify "$log" "${opts[@]}" --out "$tmp/single/$a.json" >/dev/null 2>&1 || fail "$a: identify"
  cmp -s "$out/$a.json" "$tmp/single/$a.json" && ok || fail "$a: batch model differs from identify's"
done

expect_failed() {  # LOG EXPECTED_SUBSTRING
  local log="$1" want="$2" msg
  msg=$(field "$summary" "$log" 7)
  if [ "$(field "$summary" "$log" 2)" != failed ]; then fail "$(basename "$log"): status $(field "$summary" "$log" 2)"; return; fi
  [ -z "$(field "$summary" "$log" 3)$(field "$summary" "$log" 4)$(field "$summary" "$log" 5)" ] || fail "$log: numbers on a failed row"
  case "$msg" in *"$log"*) ;; *) fail "$log: message does not name the file: $msg"; return ;; esac
  case "$msg" in *"$want"*) ok ;; *) fail "$log: message lacks '$want': $msg" ;; esac
  [ ! -e "$out/$(basename "$log" .csv).json" ] || fail "$log: a model was written"
  grep -qF -- "$want" "$tmp/err" || fail "$log: the error is not on stderr"
}
expect_failed "$logs/token.csv" "token.csv:23:"
expect_failed "$logs/token.csv" "expected a number in column 'x1', found 'abc'"
expect_failed "$logs/few.csv" "only 7 usable samples for 13 library terms"
expect_failed "$logs/constant.csv" "rank deficient"
expect_failed "$odd" "$odd"
field "$summary" "$logs/notes.txt" 2 >/dev/null && fail "notes.txt matched --glob '*.csv'" || ok
# Nothing but the models and the summary: no temporaries left.
extra=$(ls -A "$out" | grep -v -e '^osc[123]\.json$' -e '^summary\.csv$')
[ -z "$extra" ] && ok || fail "unexpected files in the output folder: $extra"

# A second run skips every up-to-date model, leaves it untouched and reads its term count.
for a in $good; do cp -p "$out/$a.json" "$tmp/$a.first"; done
"$mfdc" batch "$logs" "${opts[@]}" --out "$out" >"$tmp/stdout" 2>"$tmp/err"
rc=$?
[ "$rc" -eq 1 ] && ok || fail "second run: exit code $rc"
grep -q "^7 logs: 0 ok, 0 warning, 3 skipped, 4 failed" "$tmp/stdout" && ok || { fail "second run: stdout"; cat "$tmp/stdout"; }
for a in $good; do
  [ "$(field "$summary" "$logs/$a.csv" 2)" = skipped ] || fail "second run: $a $(field "$summary" "$logs/$a.csv" 2)"
  [ "$(field "$summary" "$logs/$a.csv" 3)" = 5 ] || fail "second run: $a active terms"
  [ "$out/$a.json" -nt "$tmp/$a.first" ] && fail "second run: $a rewritten"
  [ "$out/$a.json" -ot "$tmp/$a.first" ] && fail "second run: $a older"
done
[ "$(field "$summary" "$logs/few.csv" 2)" = failed ] && ok || fail "second run: few.csv not failed again"
# A log newer than its model is identified again, the others still skipped.
touch -d "+5 seconds" "$logs/osc2.csv"
"$mfdc" batch "$logs" "${opts[@]}" --out "$out" >"$tmp/stdout" 2>"$tmp/err"
[ "$(field "$summary" "$logs/osc2.csv" 2)" = ok ] && ok || fail "touched log not redone"
[ "$(field "$summary" "$logs/osc1.csv" 2)" = skipped ] && ok || fail "untouched log redone"
# Other options redo every model, and the summary says why; the same options again skip them.
"$mfdc" batch "$logs" "${opts[@]}" --max-sweeps 9 --out "$out" >"$tmp/stdout" 2>"$tmp/err"
[ "$(field "$summary" "$logs/osc1.csv" 2)" = ok ] && ok || fail "--max-sweeps 9: osc1 not redone"
[ "$(field "$summary" "$logs/osc1.csv" 7)" = "redone: the options changed" ] && ok ||
  fail "--max-sweeps 9: osc1's message '$(field "$summary" "$logs/osc1.csv" 7)'"
"$mfdc" batch "$logs" "${opts[@]}" --max-sweeps 9 --out "$out" >"$tmp/stdout" 2>"$tmp/err"
[ "$(field "$summary" "$logs/osc1.csv" 2)" = skipped ] && ok || fail "--max-sweeps 9 again: osc1 not skipped"
# A model whose record of its options is of another type (hand-edited) is redone, not failed with
# the JSON library's text ("type must be string").
jq '.options.made_from.options_digest = 5' "$out/osc1.json" >"$tmp/edited.json" && mv "$tmp/edited.json" "$out/osc1.json"
"$mfdc" batch "$logs" "${opts[@]}" --max-sweeps 9 --out "$out" >"$tmp/stdout" 2>"$tmp/err"
[ "$(field "$summary" "$logs/osc1.csv" 7)" = "redone: the options changed" ] && ok ||
  fail "edited digest: osc1's message '$(field "$summary" "$logs/osc1.csv" 7)'"
# A model made by another build of mfdc is redone: its numbers may differ from this one's.
jq '.options.made_from.program = "mfdc 0.0.1 (commit 0123456789ab)"' "$out/osc2.json" >"$tmp/edited.json" && mv "$tmp/edited.json" "$out/osc2.json"
"$mfdc" batch "$logs" "${opts[@]}" --max-sweeps 9 --out "$out" >"$tmp/stdout" 2>"$tmp/err"
case "$(field "$summary" "$logs/osc2.csv" 7)" in
  "redone: made by mfdc 0.0.1 (commit 0123456789ab), not by this mfdc "*) ok ;;
  *) fail "other program: osc2's message '$(field "$summary" "$logs/osc2.csv" 7)'" ;;
esac
[ "$(field "$summary" "$logs/osc1.csv" 2)" = skipped ] && ok || fail "other program: osc1 not skipped"
# --force redoes everything, on one thread too, with the same bytes.
for jobs in 1 2; do
  "$mfdc" batch "$logs" "${opts[@]}" --force --jobs "$jobs" --out "$out" >"$tmp/stdout" 2>"$tmp/err"
  grep -q "^7 logs: 3 ok, 0 warning, 0 skipped, 4 failed" "$tmp/stdout" && ok || { fail "--force --jobs $jobs: stdout"; cat "$tmp/stdout"; }
  # osc2.csv was touched since identify's run, which its model records (options.made_from).
  for a in $good; do
    cmp -s <(jq 'del(.options.made_from)' "$out/$a.json") <(jq 'del(.options.made_from)' "$tmp/single/$a.json") ||
      fail "--force --jobs $jobs: $a differs"
  done
done

# A log long enough (80,000 regression rows) to be reduced in several row ranges: batch --jobs N
# writes the model identify writes on N threads.
cat >"$tmp/long.json" <<'JSON'
{"format": "mfdc-scenario/1", "sample_time": 1e-3, "duration": 80,
 "inputs_schedule": [{"type": "random", "t_start": 0, "t_end": 80, "hold": 0.25, "amplitude": 1, "seed": 4}],
 "agents": [{"name": "long", "model": "linear", "A": [[-0.1, 2], [-2, -0.1]], "B": [[1], [0]], "x0": [1, 0]}]}
JSON
"$mfdc" simulate --scenario "$tmp/long.json" --out "$tmp/long" >/dev/null || fail "simulate long"
for jobs in 1 2; do
  OMP_NUM_THREADS=$jobs "$mfdc" identify "$tmp/long/long.csv" --out "$tmp/long-identify-$jobs.json" >/dev/null 2>&1 || fail "identify long"
  "$mfdc" batch "$tmp/long" --jobs "$jobs" --out "$tmp/long-batch-$jobs" >/dev/null 2>&1 || fail "batch long --jobs $jobs"
  cmp -s "$tmp/long-batch-$jobs/long.json" "$tmp/long-identify-$jobs.json" && ok || fail "long log --jobs $jobs differs from identify on $jobs threads"
done

# Only good logs: exit code 0.
mkdir "$tmp/clean"
cp "$logs"/osc*.csv "$tmp/clean/"
"$mfdc" batch "$tmp/clean" --glob 'osc[12].csv' --out "$tmp/clean" >"$tmp/stdout" 2>"$tmp/err" && ok || { fail "clean batch"; cat "$tmp/err"; }
[ "$(wc -l <"$tmp/clean/summary.csv")" -eq 3 ] && ok || fail "--glob 'osc[12].csv': expected 2 rows"
# The summary written into the logs' folder is not taken for a log on the next run.
"$mfdc" batch "$tmp/clean" --out "$tmp/clean" >"$tmp/stdout" 2>"$tmp/err" && ok || { fail "summary taken for a log"; cat "$tmp/err"; }

# A progress bar when stderr is a terminal: redrawn in place, no per-log lines.
if command -v script >/dev/null 2>&1; then
  script -qec "\"$mfdc\" batch \"$tmp/clean\" --glob 'osc*.csv' --force --out \"$tmp/tty\"" /dev/null >"$tmp/tty.txt" 2>&1 </dev/null
  if grep -q '3/3 logs, 0 failed, 0 skipped' "$tmp/tty.txt" && ! grep -q '^\[1/3\]' "$tmp/tty.txt"; then ok; else fail "terminal progress:"; cat -v "$tmp/tty.txt"; fi
fi

# A log whose model diverges when simulated on it (a mutated log of the mutation campaign, whose
# 13-term model runs away): status warning, the reason in the message, no validation error.
mkdir "$tmp/div"
cp "$root/tests/data/diverging_model_log.csv" "$tmp/div/fan.csv"
"$mfdc" batch "$tmp/div" --jobs 1 --out "$tmp/div-models" >"$tmp/stdout" 2>"$tmp/err" || fail "diverging model: batch failed"
[ "$(field "$tmp/div-models/summary.csv" "$tmp/div/fan.csv" 2)" = warning ] && ok || fail "diverging model: status $(field "$tmp/div-models/summary.csv" "$tmp/div/fan.csv" 2)"
case "$(field "$tmp/div-models/summary.csv" "$tmp/div/fan.csv" 7)" in *"diverges when simulated"*) ok ;; *) fail "diverging model: message" ;; esac
[ -z "$(field "$tmp/div-models/summary.csv" "$tmp/div/fan.csv" 5)" ] && ok || fail "diverging model: a validation error"

# Bad options and folders: refused before anything is written.
check jobs-zero "--jobs 0: expected" -- "$mfdc" batch "$logs" --jobs 0 --out "$tmp/none"
check jobs-negative "--jobs -3: expected" -- "$mfdc" batch "$logs" --jobs -3 --out "$tmp/none"
check jobs-text "--jobs" -- "$mfdc" batch "$logs" --jobs many --out "$tmp/none"
check sg-window "--sg-window 10: expected" -- "$mfdc" batch "$logs" --sg-window 10 --out "$tmp/none"
check backend "--backend lapack" -- "$mfdc" batch "$logs" --backend lapack --out "$tmp/none"
check no-match "no file matches --glob '*.log'" -- "$mfdc" batch "$logs" --glob '*.log' --out "$tmp/none"
check no-folder "$tmp/missing: not a folder" -- "$mfdc" batch "$tmp/missing" --out "$tmp/none"
check no-out "--out" -- "$mfdc" batch "$logs"
mkdir "$tmp/dup"
cp "$logs/osc1.csv" "$tmp/dup/a.csv"; cp "$logs/osc1.csv" "$tmp/dup/a.txt"
check same-stem "would both write the model $tmp/none/a.json" -- "$mfdc" batch "$tmp/dup" --glob 'a.*' --out "$tmp/none"

echo "$pass passed, $fails failed"
[ "$fails" -eq 0 ]
