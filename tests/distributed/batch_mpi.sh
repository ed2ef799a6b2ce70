#!/usr/bin/env bash
# CLI test of batch over 2 MPI ranks: the same folder of good and bad logs identified by
# `mpiexec -n 2 mfdc batch` and by one process; the summaries agree up to the seconds column, every
# model is byte-identical, the bad logs are failed rows naming their file, the exit code is 1 from
# both; bad options under mpiexec are refused with one line and exit code 1, no hang.
#   bash batch_mpi.sh <mfdc> <repo> <mpiexec> <mpiexec flags...>
set -u
mfdc="$1"
root="$2"
mpiexec="$3"
shift 3
# --quiet: Open MPI's own notice that a rank exited non-zero would add lines to stderr.
mpi=("$mpiexec" -n 2 --quiet "$@")
source "$root/tests/cli/cli_checks.bash"
# The summary without its seconds column (the 6th), which differs from run to run.
timeless() { fields "$1" | awk -F'\t' 'BEGIN { OFS = "\t" } { $6 = ""; print }'; }
now() { date +%s.%N; }

logs="$tmp/logs"
"$mfdc" simulate --scenario "$root/tests/data/small_scenario.json" --out "$logs" >/dev/null || { echo "FAIL simulate"; exit 1; }
# Bad logs as in tests/cli/batch_cli.sh: a non-numeric cell, too few samples, a constant input,
# and a header-only file whose name needs CSV quoting.
cp "$logs/osc1.csv" "$logs/token.csv"; sed -i '23s/^\([^,]*\),[^,]*,/\1,abc,/' "$logs/token.csv"
head -8 "$logs/osc1.csv" >"$logs/few.csv"
awk -F, 'BEGIN { OFS = "," } NR == 1 { print; next } { $4 = 0.5; print }' "$logs/osc2.csv" >"$logs/constant.csv"
odd="$logs/bad,\"name\".csv"
head -1 "$logs/osc1.csv" >"$odd"
touch -d "-10 seconds" "$logs"/*

opts=(--t-end 10 --threshold 0.05 --no-normalize-columns --jobs 1)
t0=$(now)
"$mfdc" batch "$logs" "${opts[@]}" --out "$tmp/single" >"$tmp/single.out" 2>"$tmp/single.err"
rc_single=$?
t1=$(now)
"${mpi[@]}" "$mfdc" batch "$logs" "${opts[@]}" --out "$tmp/mpi" >"$tmp/mpi.out" 2>"$tmp/mpi.err"
rc_mpi=$?
t2=$(now)
awk -v a="$t0" -v b="$t1" -v c="$t2" 'BEGIN { printf "times: one process %.2f s, mpiexec -n 2 %.2f s\n", b - a, c - b }'

[ "$rc_single" -eq 1 ] && ok || fail "single process: exit code $rc_single, expected 1"
[ "$rc_mpi" -eq 1 ] && ok || { fail "mpiexec -n 2: exit code $rc_mpi, expected 1"; cat "$tmp/mpi.err"; }
[ "$(wc -l <"$tmp/mpi/summary.csv")" -eq 8 ] && ok || { fail "mpi summary: expected 8 lines"; cat "$tmp/mpi/summary.csv"; }
if diff <(timeless "$tmp/single/summary.csv") <(timeless "$tmp/mpi/summary.csv") >"$tmp/diff"; then ok; else
  fail "summaries differ (beyond the seconds column):"; cat "$tmp/diff"
fi
# The same models, byte for byte, and nothing else (no temporaries, one summary).
[ "$(ls -A "$tmp/single")" = "$(ls -A "$tmp/mpi")" ] && ok || fail "output folders differ: $(ls -A "$tmp/mpi")"
for m in "$tmp/single"/*.json; do
  cmp -s "$m" "$tmp/mpi/$(basename "$m")" && ok || fail "$(basename "$m"): the mpi model differs"
done
[ "$(ls "$tmp/mpi"/*.json | wc -l)" -eq 3 ] && ok || fail "expected 3 models"
# Rank 0 alone reports: one progress line per log, one summary line, one closing error.
[ "$(grep -c '^\[[1-7]/7\] ' "$tmp/mpi.err")" -eq 7 ] && ok || { fail "mpi: expected 7 progress lines"; cat "$tmp/mpi.err"; }
grep -q "^7 logs: 3 ok, 0 warning, 0 skipped, 4 failed; .* on 2 ranks x 1 threads" "$tmp/mpi.out" && [ "$(wc -l <"$tmp/mpi.out")" -eq 1 ] &&
  ok || { fail "mpi: stdout"; cat "$tmp/mpi.out"; }
[ "$(grep -c '^mfdc: error: 4 of 7 logs failed' "$tmp/mpi.err")" -eq 1 ] && ok || { fail "mpi: closing message"; cat "$tmp/mpi.err"; }
for bad in token few constant; do
  log="$logs/$bad.csv"
  [ "$(field "$tmp/mpi/summary.csv" "$log" 2)" = failed ] && ok || fail "$bad: not a failed row"
  case "$(field "$tmp/mpi/summary.csv" "$log" 7)" in *"$log"*) ok ;; *) fail "$bad: the message does not name the log" ;; esac
done
case "$(field "$tmp/mpi/summary.csv" "$logs/token.csv" 7)" in *"token.csv:23:"*) ok ;; *) fail "token: message" ;; esac
[ "$(field "$tmp/mpi/summary.csv" "$odd" 2)" = failed ] && ok || fail "odd name: not a failed row"

# A second run over the ranks skips what is up to date on whichever rank owns it.
"${mpi[@]}" "$mfdc" batch "$logs" "${opts[@]}" --out "$tmp/mpi" >"$tmp/mpi.out" 2>"$tmp/mpi.err"
grep -q "^7 logs: 0 ok, 0 warning, 3 skipped, 4 failed" "$tmp/mpi.out" && ok || { fail "mpi second run"; cat "$tmp/mpi.out"; }
# More ranks than logs: the second rank has nothing to do; exit code 0 on both.
"${mpi[@]}" "$mfdc" batch "$logs" --glob 'osc1.csv' "${opts[@]}" --out "$tmp/one" >"$tmp/one.out" 2>"$tmp/one.err" &&
  ok || { fail "one log over two ranks"; cat "$tmp/one.err"; }
cmp -s "$tmp/one/osc1.json" "$tmp/single/osc1.json" && [ "$(wc -l <"$tmp/one/summary.csv")" -eq 2 ] && ok || fail "one log over two ranks: output"

# Refused on rank 0 with one message, exit code 1 from every rank, nothing written.
check jobs-zero "--jobs 0: expected" -- "${mpi[@]}" "$mfdc" batch "$logs" --jobs 0 --out "$tmp/none"
check sg-window "--sg-window 10: expected" -- "${mpi[@]}" "$mfdc" batch "$logs" --sg-window 10 --out "$tmp/none"
check no-match "no file matches --glob '*.log'" -- "${mpi[@]}" "$mfdc" batch "$logs" --glob '*.log' --out "$tmp/none"
check no-folder "$tmp/missing: not a folder" -- "${mpi[@]}" "$mfdc" batch "$tmp/missing" --out "$tmp/none"

echo "$pass passed, $fails failed"
[ "$fails" -eq 0 ]
