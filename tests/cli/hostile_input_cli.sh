#!/usr/bin/env bash
# CLI tests of hostile input (docs/input-rules.md): deep nesting, duplicate keys, out-of-range
# and fractional numbers, agent names that would leave the output folder, a diverging agent, a
# model whose term names would be costly to enumerate, stale temporaries of a killed batch, and
# messages that stay one printable line whatever the input held.
set -u
mfdc="$1"
root="$2"
source "$(dirname "$0")/cli_checks.bash"

# A scenario with FIELD spliced into its one agent's or its top-level object.
scenario() {  # scenario FILE TOP_LEVEL_EXTRA AGENT_NAME_JSON
  cat >"$1" <<JSON
{"format": "mfdc-scenario/1", "sample_time": 1e-2, "duration": 2 $2,
 "agents": [{"name": $3, "model": "linear", "A": [[-0.1, 2], [-2, -0.1]], "B": [[1], [0]], "x0": [1, 0]}]}
JSON
}
nested() { printf '%*s' "$1" '' | tr ' ' '['; printf '%*s' "$1" '' | tr ' ' ']'; }

# Nesting 70,000 deep in a scenario field and in a model's "fit": refused before parsing, with
# the line and column where the limit is passed (this crashed the stack before).
scenario "$tmp/deep.json" ", \"description\": $(nested 70000)" '"a"'
check deep-scenario "deep.json:1:" -- "$mfdc" simulate --scenario "$tmp/deep.json" --out "$tmp/none"
grep -qF "expected JSON nested at most 100 levels deep" "$tmp/err" || fail "deep-scenario message: $(cat "$tmp/err")"
model() {  # model FILE STATES_JSON TERMS_JSON [EXTRA]
  cat >"$1" <<JSON
{"format": "mfdc-model/1", "kind": "dynamics", "states": $2, "inputs": ["u"], "terms": $3,
 "coefficients": {}${4:-}}
JSON
}
model "$tmp/deep_model.json" '["x1", "x2"]' '["x1"]' ", \"fit\": $(nested 70000)"
printf 't,x1,x2,u\n0,1,0,0\n0.1,1,0,0\n0.2,1,0,0\n' >"$tmp/log.csv"
check deep-model "deep_model.json:2:" -- "$mfdc" validate "$tmp/deep_model.json" "$tmp/log.csv"

# A key given twice: the last no longer silently wins.
scenario "$tmp/twice.json" ', "duration": 3' '"a"'
check duplicate-key "twice.json: duration: expected each key once in an object, found it twice" -- \
  "$mfdc" simulate --scenario "$tmp/twice.json" --out "$tmp/none"

# Numbers: fractional, out of range or negative where an integer or a positive time is needed.
for bad in 'substeps": 1.5' 'substeps": 10000000' 'substeps": 1e308' 'noise": {"seed": -1}' 'noise": {"seed": 0.5}' \
           'identification": {"t_end": -3}'; do
  scenario "$tmp/bad.json" ", \"$bad" '"a"'
  check "number ${bad%%\"*}" "bad.json: ${bad%%\"*}" -- "$mfdc" simulate --scenario "$tmp/bad.json" --out "$tmp/none"
done
scenario "$tmp/bad.json" ', "substeps": 1e308' '"a"'
"$mfdc" simulate --scenario "$tmp/bad.json" --out "$tmp/none" 2>"$tmp/err"
grep -qF "found 1e+308" "$tmp/err" && ok || fail "substeps 1e308 shown as: $(cat "$tmp/err")"
printf '{"format": "mfdc-scenario/1", "duration": 1e400}' >"$tmp/overflow.json"
check overflow "overflow.json: not valid JSON: number overflow" -- "$mfdc" simulate --scenario "$tmp/overflow.json" --out "$tmp/none"
grep -q "json.exception" "$tmp/err" && fail "overflow: library text in the message"

# Agent names become file names: nothing may leave --out or hide in it.
for name in '"../escape"' "\"$tmp/abs\"" '""' '"a\nb"' '"a\u0000b"' '".hidden"' '"a/b"'; do
  scenario "$tmp/name.json" "" "$name"
  check "name $name" "name: expected 1 to 100 characters of [A-Za-z0-9._-]" -- \
    "$mfdc" simulate --scenario "$tmp/name.json" --out "$tmp/none"
done
[ -e "$tmp/escape.csv" ] || [ -e "$tmp/abs.csv" ] && fail "a log was written outside --out"

# One agent diverging: exit 1 and no logs at all, not the other agents' ones.
cat >"$tmp/diverge.json" <<'JSON'
{"format": "mfdc-scenario/1", "sample_time": 0.1, "duration": 100,
 "agents": [{"name": "calm", "model": "linear", "A": [[-1, 0], [0, -1]], "B": [[1], [0]], "x0": [1, 0]},
            {"name": "wild", "model": "linear", "A": [[5, 0], [0, 5]], "B": [[1], [0]], "x0": [1, 0]}]}
JSON
check diverge "diverge.json: agent 'wild' diverged" -- "$mfdc" simulate --scenario "$tmp/diverge.json" --out "$tmp/none"
mkdir -p "$tmp/kept"
check diverge-existing "1 of 2 agents failed; no logs written" -- "$mfdc" simulate --scenario "$tmp/diverge.json" --out "$tmp/kept"
[ -z "$(ls -A "$tmp/kept")" ] && ok || fail "diverge: left in --out: $(ls -A "$tmp/kept")"

# Term names are parsed, not looked up among every term of their degree: 7 states and x1^12
# (about 50,000 terms of degree <= 12 over 8 variables) load at once.
printf 't,x1,x2,x3,x4,x5,x6,x7,u\n' >"$tmp/log7.csv"
for i in $(seq 0 40); do printf '%s,1,0,0,0,0,0,0,0\n' "$(awk -v i="$i" 'BEGIN { print i / 10 }')" >>"$tmp/log7.csv"; done
model "$tmp/x12.json" '["x1", "x2", "x3", "x4", "x5", "x6", "x7"]' '["x1^12", "x2*u"]'
"$mfdc" validate "$tmp/x12.json" "$tmp/log7.csv" >"$tmp/stdout" 2>"$tmp/err" && ok || { fail "x1^12 model:"; cat "$tmp/err"; }
model "$tmp/x13.json" '["x1", "x2"]' '["x1^13"]'
check degree "x13.json: library term 'x1^13': expected a canonical term" -- "$mfdc" validate "$tmp/x13.json" "$tmp/log.csv"
names=$(awk 'BEGIN { printf "\"x0\""; for (i = 1; i < 3000; ++i) printf ", \"x%d\"", i }')
model "$tmp/wide_model.json" "[$names]" '["x1"]'
check many-states "wide_model.json: states: expected a list of at most 1000 strings, found a list of 3000 items" -- \
  "$mfdc" validate "$tmp/wide_model.json" "$tmp/log.csv"

# Messages: control bytes escaped, long input cut, no library text.
model "$tmp/odd.json" '["x1", "x2"]' '["x1\u0001\u001b[31m'"$(printf 'y%.0s' $(seq 1 2000))"'"]'
check odd-term "odd.json: library term 'x1\\x01\\x1b[31m" -- "$mfdc" validate "$tmp/odd.json" "$tmp/log.csv"
[ "$(wc -c <"$tmp/err")" -lt 300 ] && ok || fail "odd-term: message of $(wc -c <"$tmp/err") bytes"
model "$tmp/type.json" '["x1", 7]' '["x1"]'
check type "type.json: states[1]: expected a string, found 7" -- "$mfdc" validate "$tmp/type.json" "$tmp/log.csv"

# A wide log: more library terms than samples is refused before any smoothing or factoring; a
# library past the term limit before it is built.
header="t"; row="0"
for i in $(seq 1 23); do header="$header,x$i"; row="$row,0"; done
{ echo "$header,u"; for i in $(seq 0 800); do echo "$i${row#0},$((i % 7))"; done; } >"$tmp/wide.csv"
check wide-log "only 801 usable samples for" -- "$mfdc" identify "$tmp/wide.csv" --out "$tmp/none/m.json"
header="t"; row="0"
for i in $(seq 1 59); do header="$header,x$i"; row="$row,0"; done
{ echo "$header,u"; for i in $(seq 0 20); do echo "$i${row#0},$((i % 7))"; done; } >"$tmp/wider.csv"
check wider-log "wider.csv: library 'paper': family 'poly:2-3' takes the library past 10000 terms" -- "$mfdc" identify "$tmp/wider.csv" --out "$tmp/none/m.json"

# A batch killed between writing a model's temporary and renaming it: the next run removes it
# (its writer is gone), and leaves a live process's temporary alone.
"$mfdc" simulate --scenario "$root/tests/data/small_scenario.json" --out "$tmp/logs" >/dev/null || fail "simulate"
mkdir -p "$tmp/models"
dead=$(sh -c 'echo $$')
: >"$tmp/models/osc1.json.tmp.$dead"
: >"$tmp/models/osc2.json.tmp.$$"
"$mfdc" batch "$tmp/logs" --t-end 10 --out "$tmp/models" >/dev/null 2>"$tmp/err" || { fail "batch:"; cat "$tmp/err"; }
[ ! -e "$tmp/models/osc1.json.tmp.$dead" ] && ok || fail "batch: stale temporary kept"
[ -e "$tmp/models/osc2.json.tmp.$$" ] && ok || fail "batch: a live process's temporary removed"

# Found by scripts/mutation-campaign: an edge list that leaves agents apart was refused without
# naming the file; a network.json whose agent count is not the logs' was read as theirs.
printf 'from,to\n' >"$tmp/no_edges.csv"
rm -f "$tmp/models/"*.tmp.*
check design-disconnected "--graph $tmp/no_edges.csv: graph is disconnected" -- \
  "$mfdc" design --models "$tmp/models" --graph "$tmp/no_edges.csv" --out "$tmp/none"
check control-disconnected "--graph $tmp/no_edges.csv: graph is disconnected" -- \
  "$mfdc" control --scenario "$root/tests/data/small_scenario.json" --models "$tmp/models" --graph "$tmp/no_edges.csv" \
  --t-end 1 --out "$tmp/none"
"$mfdc" control --scenario "$root/tests/data/small_scenario.json" --models "$tmp/models" --t-end 4 --excitation 0.5 \
  --logs "$tmp/net" --out "$tmp/net_run" >/dev/null 2>"$tmp/err" || { fail "control --logs:"; cat "$tmp/err"; }
sed -i 's/"agents": 3/"agents": 7/' "$tmp/net/network.json"
check network-agents "network.json: agents: expected 3, the number of agent_<i>.csv logs in" -- \
  "$mfdc" network-identify --logs "$tmp/net" --out "$tmp/none"
sed -i 's/"agents": 7/"agents": 3/' "$tmp/net/network.json"
sed -i 's/"inner_coupling": \[/"inner_coupling": [[1, 2], [3, 4], [5, 6]], "old_coupling": [/' "$tmp/net/network.json"
check network-coupling "network.json: inner_coupling: inner coupling 0 is 3 x 2, expected 2 x 2" -- \
  "$mfdc" network-identify --logs "$tmp/net" --out "$tmp/none"
# Also found by it: a diverging closed loop and an out-of-range --time-tolerance named no source.
"$mfdc" control --scenario "$tmp/diverge.json" --graph path --protocol none --dynamics true --t-end 100 --out "$tmp/wild" \
  >/dev/null 2>"$tmp/err" && fail "control diverge: exit 0"
[ "$(wc -l <"$tmp/err")" -eq 1 ] && grep -qF "diverge.json: true dynamics: the network diverged" "$tmp/err" && ok ||
  fail "control diverge: $(cat "$tmp/err")"
check time-tolerance "--time-tolerance 1e+20: expected a number in (0, 1)" -- \
  "$mfdc" identify "$tmp/log.csv" --time-tolerance 1e20 --out "$tmp/none/m.json"
# Bounded work: a --t-end of 1e7 s at the 10 ms step (10^9 RK4 steps) did not end within the campaign's 20 s.
check rk4-steps "--t-end 1e+07 / --step 0.01: expected at most 1e+08 RK4 steps, found 1e+09" -- \
  "$mfdc" control --scenario "$root/tests/data/small_scenario.json" --models "$tmp/models" --t-end 1e7 --step 0.01 \
  --out "$tmp/none"

# Found by the campaign too: a coupling factor that overflows the gains was refused by the design
# ladder under another name, and a graph too small for its agents did not say whose agents.
check coupling-factor "--coupling-factor 1e+308: expected a number in (0, 1e6]" -- \
  "$mfdc" control --scenario "$root/tests/data/small_scenario.json" --models "$tmp/models" --coupling-factor 1e308 \
  --t-end 1 --out "$tmp/none"
jq '.agents |= .[:2]' "$root/tests/data/small_scenario.json" >"$tmp/two.json"
check ring-of-two "ring graph needs n >= 3 agents (n = 2) (the 2 agents of $tmp/two.json)" -- \
  "$mfdc" control --scenario "$tmp/two.json" --graph ring --t-end 1 --out "$tmp/none"

# Valid input once refused: one agent tracking the leader it is pinned to.
cat >"$tmp/one.json" <<'JSON'
{"format": "mfdc-scenario/1", "sample_time": 1e-3, "duration": 20,
 "inputs_schedule": [{"type": "random", "t_start": 0, "t_end": 10, "hold": 0.25, "amplitude": 1, "seed": 4}],
 "agents": [{"name": "osc", "model": "linear", "A": [[-0.1, 2], [-2, -0.1]], "B": [[1], [0]], "x0": [1, 0]}]}
JSON
if "$mfdc" control --scenario "$tmp/one.json" --graph path --protocol tracking --leader 0 --reference 1 --feedforward \
     --t-end 40 --out "$tmp/track" >/dev/null 2>"$tmp/err"; then
  te=$(grep '"tracking_error":' "$tmp/track/metrics.json" | sed 's/.*: *\([-0-9.eE+]*\).*/\1/')
  awk -v t="$te" 'BEGIN { exit !(t < 1e-3) }' && ok || fail "one-agent tracking error $te"
else
  fail "one-agent tracking:"; cat "$tmp/err"
fi
check one-agent-consensus "consensus needs at least 2 agents (N = 1)" -- \
  "$mfdc" control --scenario "$tmp/one.json" --graph path --protocol consensus --t-end 1 --out "$tmp/none"

echo "hostile input: $pass passed, $fails failed"
[ "$fails" -eq 0 ]
