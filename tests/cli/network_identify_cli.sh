#!/usr/bin/env bash
# CLI tests of network-identify on logs that control --excitation --logs writes: a small
# Watts-Strogatz network of heterogeneous oscillators recovered exactly (every edge, weights and
# agent coefficients within 1e-3), independently and with --symmetric; bad input refused with one
# line naming the file or option; a rank-deficient candidate set reported, with no graph written.
set -u
mfdc="$1"
source "$(dirname "$0")/cli_checks.bash"
metric() { jq -r ".$2" "$1/network_metrics.json"; }
below() { awk -v a="$1" -v b="$2" 'BEGIN { exit !(a != "null" && a + 0 < b + 0) }'; }

"$mfdc" scenario --agents 12 --spread 0.3 --out "$tmp/sc.json" >/dev/null || fail "scenario"
"$mfdc" control --scenario "$tmp/sc.json" --graph ws:k=4,p=0.2 --gain 0.5,0.2 --dynamics true --t-end 8 --step 2e-3 \
  --excitation 1 --logs "$tmp/logs" --out "$tmp/control" >"$tmp/control.out" 2>&1 || { fail "control --logs"; cat "$tmp/control.out"; }
true_edges=$(($(wc -l <"$tmp/logs/graph.csv") - 1))

for mode in independent symmetric; do
  flag=""
  [ "$mode" = symmetric ] && flag="--symmetric"
  out="$tmp/net-$mode"
  if "$mfdc" network-identify --logs "$tmp/logs" $flag --truth "$tmp/logs/graph.csv" --out "$out" >"$tmp/ni.out" 2>&1; then
    ok
  else
    fail "network-identify $mode"
    cat "$tmp/ni.out"
    continue
  fi
  [ "$(metric "$out" status)" = ok ] && ok || fail "$mode: status $(metric "$out" status)"
  [ "$(metric "$out" precision)" = 1 ] && ok || fail "$mode: precision $(metric "$out" precision)"
  [ "$(metric "$out" recall)" = 1 ] && ok || fail "$mode: recall $(metric "$out" recall)"
  below "$(metric "$out" weight_max_error)" 1e-3 && ok || fail "$mode: weight error $(metric "$out" weight_max_error)"
  below "$(metric "$out" agent_coefficient_max_error)" 1e-3 && ok ||
    fail "$mode: coefficient error $(metric "$out" agent_coefficient_max_error)"
  [ $(($(grep -vc '^#' "$out/graph.csv") - 1)) -eq "$true_edges" ] && ok || fail "$mode: graph.csv has the wrong number of edges"
  [ "$(head -1 "$out/graph.csv")" = "from,to,weight" ] && ok || fail "$mode: graph.csv header"
  [ -s "$out/agent_11.json" ] && [ ! -e "$out/agent_12.json" ] && ok || fail "$mode: agent models"
  jq -e '.fit.coupling | length > 0' "$out/agent_0.json" >/dev/null && ok || fail "$mode: agent_0.json lacks its coupling"
  for key in seconds.total peak_rss_mib unknowns compressed_rows; do
    [ "$(metric "$out" "$key")" != null ] && ok || fail "$mode: network_metrics.json lacks $key"
  done
done
# Without --truth the graph metrics are null, not made up.
"$mfdc" network-identify --logs "$tmp/logs" --candidates knn:6 --out "$tmp/notruth" >/dev/null 2>&1 || fail "without --truth"
[ "$(metric "$tmp/notruth" precision)" = null ] && [ "$(metric "$tmp/notruth" weight_max_error)" = null ] && ok ||
  fail "without --truth: precision/weight error should be null"

# Bad input: one line naming the file or option, nothing written.
printf 'from,to\n1,0\n99,2\n' >"$tmp/cand.csv"
check "unknown candidate" "cand.csv:3" -- "$mfdc" network-identify --logs "$tmp/logs" --candidates "$tmp/cand.csv" --out "$tmp/none"
check "bad knn" "--candidates knn:0" -- "$mfdc" network-identify --logs "$tmp/logs" --candidates knn:0 --out "$tmp/none"
check "bad shared" "--shared x9" -- "$mfdc" network-identify --logs "$tmp/logs" --shared x9 --out "$tmp/none"
check "bad coupling" "--coupling" -- "$mfdc" network-identify --logs "$tmp/logs" --coupling '1,2;3' --out "$tmp/none"
check "bad solver" "--solver qr" -- "$mfdc" network-identify --logs "$tmp/logs" --solver qr --out "$tmp/none"
mkdir -p "$tmp/short"
cp "$tmp/logs"/agent_*.csv "$tmp/logs/network.json" "$tmp/short/"
head -n 1000 "$tmp/logs/agent_3.csv" >"$tmp/short/agent_3.csv"
check "different lengths" "agent_3.csv: 999 samples" -- "$mfdc" network-identify --logs "$tmp/short" --out "$tmp/none"
rm "$tmp/short/agent_3.csv"
check "missing agent" "no log agent_3.csv" -- "$mfdc" network-identify --logs "$tmp/short" --out "$tmp/none"
rm "$tmp/short/network.json"
cp "$tmp/logs/agent_3.csv" "$tmp/short/"
check "no coupling" "--coupling" -- "$mfdc" network-identify --logs "$tmp/short" --out "$tmp/none"

# Two agents with the same states: their coupling is not determined; reported, no graph written.
cp "$tmp/logs/network.json" "$tmp/short/"
cp "$tmp/short/agent_0.csv" "$tmp/short/agent_1.csv"
"$mfdc" network-identify --logs "$tmp/short" --candidates knn:2 --out "$tmp/rank" >"$tmp/stdout" 2>"$tmp/err"
rc=$?
[ "$rc" -eq 1 ] && grep -q "rank deficient" "$tmp/err" && grep -q "weight 1 -> 0" "$tmp/err" && ok ||
  { fail "rank deficiency: exit $rc"; cat "$tmp/err"; }
[ "$(metric "$tmp/rank" status)" = rank_deficient ] && [ ! -e "$tmp/rank/graph.csv" ] && ok ||
  fail "rank deficiency: status or a graph was written"

# A stray log whose index overflows: refused by name (std::stoll's text before).
cp "$tmp/logs/agent_0.csv" "$tmp/short/agent_99999999999999999999.csv"
check "huge index" "agent_99999999999999999999.csv: expected agent_<i>.csv with i in 0..10000000" -- \
  "$mfdc" network-identify --logs "$tmp/short" --out "$tmp/none"

echo "network_identify_cli: $pass passed, $fails failed"
[ "$fails" -eq 0 ]
