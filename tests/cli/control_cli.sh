#!/usr/bin/env bash
# CLI tests of scenario and control: a population reaches consensus with the decay rate its
# closed-loop eigenvalues predict, tracking with feedforward holds the reference, and bad input
# (a disconnected graph, an unknown node, mismatched models, bad options) is refused with one
# line, exit code 1 and no output.
set -u
mfdc="$1"
root="$2"
source "$root/tests/cli/cli_checks.bash"
check_output="$tmp/out"
check_notes=1
json_number() { grep "\"$2\":" "$1" | head -1 | sed 's/.*: *\([-0-9.eE+]*\).*/\1/'; }

scenario="$root/tests/data/small_scenario.json"
"$mfdc" scenario --agents 40 --spread 0.3 --seed 5 --base "$scenario" --out "$tmp/pop.json" >/dev/null || fail "scenario"
# glibc's tunables change how memory is paged, not what is computed: with huge-page malloc or
# another tunable set the same command writes the same file, and metrics.json records the
# tunables the process was given (mfdc does not set any itself).
GLIBC_TUNABLES=glibc.malloc.hugetlb=1 "$mfdc" scenario --agents 40 --spread 0.3 --seed 5 --base "$scenario" \
  --out "$tmp/pop_huge_pages.json" >/dev/null || fail "scenario with glibc.malloc.hugetlb=1"
GLIBC_TUNABLES=glibc.malloc.check=0 "$mfdc" scenario --agents 40 --spread 0.3 --seed 5 --base "$scenario" \
  --out "$tmp/pop_other_tunable.json" >/dev/null || fail "scenario with another tunable set"
cmp -s "$tmp/pop.json" "$tmp/pop_huge_pages.json" || fail "scenario differs with glibc.malloc.hugetlb=1"
cmp -s "$tmp/pop.json" "$tmp/pop_other_tunable.json" || fail "scenario differs with another tunable set"
for tunables in unset glibc.malloc.check=0; do
  want="$tunables"
  run=(env GLIBC_TUNABLES="$tunables")
  [ "$tunables" = unset ] && run=(env -u GLIBC_TUNABLES) && want=""
  "${run[@]}" "$mfdc" control --scenario "$tmp/pop.json" --graph ring --dynamics true --gain 1,0 --t-end 1 \
    --out "$tmp/tunables" >/dev/null 2>&1 || fail "control with GLIBC_TUNABLES $tunables"
  seen=$(jq -r .process.glibc_tunables "$tmp/tunables/metrics.json")
  if [ "$seen" = "$want" ]; then pass=$((pass + 1)); else fail "GLIBC_TUNABLES '$tunables': the process saw '$seen', not '$want'"; fi
  rm -rf "$tmp/tunables"
done
if "$mfdc" control --scenario "$tmp/pop.json" --graph ws:k=4,p=0.1 --seed 2 --protocol consensus --t-end 60 --out "$tmp/run" >"$tmp/stdout" 2>"$tmp/err"; then
  m="$tmp/run/metrics.json"
  grep -q '"feasible": true' "$m" || fail "consensus: not feasible"
  ratio=$(json_number "$m" disagreement_ratio)
  eig=$(json_number "$m" decay_rate_eig)
  fit=$(json_number "$m" decay_rate_fit)
  awk -v r="$ratio" 'BEGIN { exit !(r < 1e-3) }' || fail "consensus: disagreement ratio $ratio"
  awk -v e="$eig" -v f="$fit" 'BEGIN { d = e - f; if (d < 0) d = -d; exit !(d < 0.15 * e) }' || fail "consensus: decay rates $eig vs $fit"
  for key in feasible margin decay_rate_eig decay_rate_fit disagreement_ratio tracking_error learned_vs_true_max_abs gains seconds; do
    grep -q "\"$key\":" "$m" || fail "metrics.json lacks $key"
  done
  head -1 "$tmp/run/trajectories.csv" | grep -q '^t,disagreement.true,disagreement.learned,agent0.x1.true,agent0.x2.true,agent0.u.true' || fail "trajectories header"
  pass=$((pass + 1))
else
  fail "consensus run:"; cat "$tmp/err"
fi
if "$mfdc" control --scenario "$scenario" --graph path --protocol tracking --leader 0 --reference 1 --feedforward --t-end 40 --out "$tmp/track" >/dev/null 2>"$tmp/err"; then
  te=$(json_number "$tmp/track/metrics.json" tracking_error)
  awk -v t="$te" 'BEGIN { exit !(t < 1e-3) }' || fail "tracking error $te"
  pass=$((pass + 1))
else
  fail "tracking run:"; cat "$tmp/err"
fi
# Without feedforward or integral action the agents settle off the reference, and the run says
# what removes the offset; with feedforward (above) it says nothing.
grep -q "proportional tracking leaves an offset" "$tmp/err" && fail "offset note with --feedforward"
if "$mfdc" control --scenario "$scenario" --graph path --protocol tracking --leader 0 --reference 1 --t-end 40 --out "$tmp/track-p" >/dev/null 2>"$tmp/err"; then
  offset=$(json_number "$tmp/track-p/metrics.json" steady_offset)
  if awk -v o="$offset" 'BEGIN { exit !(o + 0 > 1e-2) }' && grep -q -- "--feedforward (that input from the learned model) or --integral" "$tmp/err"; then
    pass=$((pass + 1))
  else
    fail "proportional tracking (offset $offset) without the note: $(cat "$tmp/err")"
  fi
else
  fail "proportional tracking run:"; cat "$tmp/err"
fi

# The control effort's quadrature error estimate (core/trapezoid_error.h), against the effort of
# a Dormand-Prince run at rtol 1e-10 (the effort one more state of its error-controlled step): on
# the steps of rk4 (1 ms) and taylor bounded to 10 ms it is the error within a factor of 2, and
# below the note's 0.1 %; taylor's own steps (seconds) are noted on stderr.
# Prints the effort and its estimate (nothing when the run fails: the checks below then fail).
effort_run() {  # name, control's options
  local name="$1"; shift
  if "$mfdc" control --scenario "$root/data/paper/scenario.json" --protocol tracking --dynamics true --t-end 20 "$@" \
      --out "$tmp/effort_$name" >/dev/null 2>"$tmp/effort_$name.err"; then
    jq -r '"\(.control_effort) \(.control_effort_error)"' "$tmp/effort_$name/metrics.json"
  fi
}
read -r effort_ref _ < <(effort_run ref --integrator dp45 --rtol 1e-10 --atol 1e-13)
[ -n "$effort_ref" ] || { fail "effort reference run:"; cat "$tmp/effort_ref.err"; }
effort_estimated() {  # name, control's options: the estimate is the error within a factor of 2
  local name="$1" effort estimate
  read -r effort estimate < <(effort_run "$@")
  if awk -v e="$effort" -v r="$effort_ref" -v s="$estimate" \
      'BEGIN { d = e - r; if (d < 0) d = -d; exit !(s > 0 && d / s > 0.5 && d / s < 2 && s < 1e-3 * e) }' &&
      ! grep -q "note: control_effort" "$tmp/effort_$name.err"; then
    pass=$((pass + 1))
  else
    fail "$name: effort $effort (estimated error $estimate) against $effort_ref"; cat "$tmp/effort_$name.err"
  fi
}
effort_estimated rk4 --integrator rk4
effort_estimated taylor_fine --integrator taylor --max-step 0.01
read -r effort estimate < <(effort_run taylor --integrator taylor)
if awk -v e="$effort" -v r="$effort_ref" -v s="$estimate" 'BEGIN { exit !(s > 0.01 * e && (e - r) > 0.01 * r) }' &&
    grep -q "note: control_effort .* error is estimated at" "$tmp/effort_taylor.err"; then
  pass=$((pass + 1))
else
  fail "taylor: effort $effort (estimated error $estimate) against $effort_ref, without the note"; cat "$tmp/effort_taylor.err"
fi

printf 'from,to\n0,1\n' >"$tmp/split.csv"
check disconnected "disconnected" -- "$mfdc" control --scenario "$scenario" --graph "$tmp/split.csv" --out "$tmp/out"
printf 'from,to\n0,1\n1,7\n' >"$tmp/unknown.csv"
check unknown-node "unknown.csv:3" -- "$mfdc" control --scenario "$scenario" --graph "$tmp/unknown.csv" --out "$tmp/out"
mkdir -p "$tmp/models"
for a in osc1 osc2 osc3; do
  printf '{"format": "mfdc-model/1", "states": ["y1", "y2"], "inputs": ["u"], "terms": ["y1"], "coefficients": {"y1": {"y1": -1}}}\n' >"$tmp/models/$a.json"
done
check model-mismatch "do not match agent 'osc1'" -- "$mfdc" control --scenario "$scenario" --models "$tmp/models" --out "$tmp/out"
check leader "--leader 9" -- "$mfdc" control --scenario "$scenario" --protocol tracking --leader 9 --out "$tmp/out"
check protocol "--protocol flock" -- "$mfdc" control --scenario "$scenario" --protocol flock --out "$tmp/out"
check gain-size "--gain has 3 entries" -- "$mfdc" control --scenario "$scenario" --gain 1,2,3 --out "$tmp/out"
check graph-spec "ws:k=3" -- "$mfdc" control --scenario "$scenario" --graph ws:k=3,p=0.1 --out "$tmp/out"
check step "--step 0" -- "$mfdc" control --scenario "$scenario" --step 0 --out "$tmp/out"
check agents "--agents 0" -- "$mfdc" scenario --agents 0 --out "$tmp/out"

check integrator "--integrator rk5" -- "$mfdc" control --scenario "$scenario" --integrator rk5 --out "$tmp/out"
check rtol "--rtol 2" -- "$mfdc" control --scenario "$scenario" --integrator dp45 --rtol 2 --out "$tmp/out"
check trajectories "--trajectories some" -- "$mfdc" control --scenario "$scenario" --trajectories some --out "$tmp/out"
jq '.agents[0] = {"name": "d1", "model": "duffing", "x0": [0.5, 0]}' "$scenario" >"$tmp/duffing.json"
check nonlinear-true "--dynamics true designs on the true models" -- "$mfdc" control --scenario "$tmp/duffing.json" --dynamics true --out "$tmp/out"

# A compact population above the expansion limit: small on disk, runs with --dynamics true only,
# records summary statistics; Dormand-Prince and RK4 agree on its final mean.
"$mfdc" scenario --agents 30000 --spread 0.3 --seed 2 --base "$scenario" --out "$tmp/big.json" >/dev/null || fail "scenario 30000"
size=$(wc -c <"$tmp/big.json")
if [ "$size" -gt 4096 ]; then fail "a 30000-agent population takes $size bytes"; else pass=$((pass + 1)); fi
check population-learned "--dynamics true" -- "$mfdc" control --scenario "$tmp/big.json" --graph ws:k=6,p=0.1 --out "$tmp/out"
for integ in rk4 dp45 taylor; do
  if "$mfdc" control --scenario "$tmp/big.json" --graph ws:k=6,p=0.1 --dynamics true --gain 1,0 --integrator $integ --step 0.02 \
      --t-end 10 --out "$tmp/pop_$integ" >"$tmp/stdout" 2>"$tmp/err"; then
    pass=$((pass + 1))
  else
    fail "population $integ run:"; cat "$tmp/err"
  fi
done
for key in total scenario graph design verify simulate; do
  if jq -e ".seconds.$key >= 0" "$tmp/pop_dp45/metrics.json" >/dev/null; then pass=$((pass + 1)); else fail "metrics.json lacks seconds.$key"; fi
done
if jq -e '.agents == 30000 and .gain_common == [1, 0] and .status == "ok"' "$tmp/pop_dp45/metrics.json" >/dev/null; then
  pass=$((pass + 1))
else
  fail "population metrics:"; jq '{agents, gain_common, status}' "$tmp/pop_dp45/metrics.json"
fi
head -1 "$tmp/pop_dp45/trajectories.csv" | grep -q '^t,disagreement.true,x1.mean.true,x1.min.true,x1.max.true' && pass=$((pass + 1)) ||
  fail "summary trajectories header: $(head -1 "$tmp/pop_dp45/trajectories.csv")"
rk4_mean=$(tail -1 "$tmp/pop_rk4/trajectories.csv" | cut -d, -f3)
dp45_mean=$(tail -1 "$tmp/pop_dp45/trajectories.csv" | cut -d, -f3)
if awk -v a="$rk4_mean" -v b="$dp45_mean" 'BEGIN { d = a - b; if (d < 0) d = -d; exit !(d < 1e-6) }'; then
  pass=$((pass + 1))
else
  fail "rk4 and dp45 final mean x1 differ: $rk4_mean vs $dp45_mean"
fi
taylor_mean=$(tail -1 "$tmp/pop_taylor/trajectories.csv" | cut -d, -f3)
if awk -v a="$taylor_mean" -v b="$dp45_mean" 'BEGIN { d = a - b; if (d < 0) d = -d; exit !(d < 1e-6) }'; then
  pass=$((pass + 1))
else
  fail "taylor and dp45 final mean x1 differ: $taylor_mean vs $dp45_mean"
fi
jq -e '.simulation.true.message | test("^taylor: [0-9]+ steps")' "$tmp/pop_taylor/metrics.json" >/dev/null && pass=$((pass + 1)) ||
  fail "taylor message: $(jq .simulation.true.message "$tmp/pop_taylor/metrics.json")"
check taylor-excitation "--integrator taylor takes the linear closed loop without a time-dependent input" -- \
  "$mfdc" control --scenario "$tmp/big.json" --dynamics true --gain 1,0 --integrator taylor --excitation 0.5 --out "$tmp/out"
check max-step "--max-step -1" -- "$mfdc" control --scenario "$scenario" --integrator dp45 --max-step -1 --out "$tmp/out"

# The baseline's gain [0.5 0.2] destabilises the modes with lambda > 11.5 (det(A - lambda B K) =
# 4.01 - 0.35 lambda for the nominal agent): a large network's unconverged Arnoldi check cannot
# say so, the growing disagreement does, and the run fails with both in the message.
"$mfdc" control --scenario "$tmp/big.json" --graph ws:k=6,p=0.1 --dynamics true --gain 0.5,0.2 --integrator dp45 --t-end 30 \
  --out "$tmp/unstable" >/dev/null 2>"$tmp/err"
rc=$?
if [ "$rc" -eq 1 ] && grep -q "looks unstable" "$tmp/err" && jq -e '.status | test("looks unstable")' "$tmp/unstable/metrics.json" >/dev/null; then
  pass=$((pass + 1))
else
  fail "unstable population: exit $rc"; cat "$tmp/err"
fi

# Identification logs of an excited closed loop: one log per agent (t, states, the excitation e),
# the graph as a directed edge list and the network's description; reproducible on any thread
# count, the noise on the states only and of the asked size; bad options refused.
logs_run() {  # logs_run DIR NOISE [extra env]
  "$mfdc" control --scenario "$tmp/pop.json" --graph ws:k=4,p=0.1 --seed 2 --dynamics true --gain 0.5,0.05 --t-end 20 \
    --step 0.01 --excitation 1 --excitation-seed 3 --log-noise "$2" --log-noise-seed 4 --logs "$1" --out "$1.out" >"$tmp/stdout" 2>"$tmp/err"
}
if logs_run "$tmp/logs" 1e-3; then
  n_logs=$(ls "$tmp/logs"/agent_*.csv | wc -l)
  [ "$n_logs" -eq 40 ] && pass=$((pass + 1)) || fail "logs: $n_logs agent logs, expected 40"
  [ "$(head -1 "$tmp/logs/agent_0.csv")" = "t,x1,x2,e" ] && pass=$((pass + 1)) || fail "logs header: $(head -1 "$tmp/logs/agent_0.csv")"
  rows=$(wc -l <"$tmp/logs/agent_39.csv")
  [ "$rows" -eq 2002 ] && pass=$((pass + 1)) || fail "logs: agent_39.csv has $rows lines, expected 2002"
  edges=$(jq .graph.edges "$tmp/logs.out/metrics.json")
  lines=$(($(wc -l <"$tmp/logs/graph.csv") - 1))
  [ "$(head -1 "$tmp/logs/graph.csv")" = "from,to,weight" ] && [ "$lines" -eq $((2 * edges)) ] && pass=$((pass + 1)) ||
    fail "graph.csv: $lines arcs for $edges undirected edges"
  if jq -e '.agents == 40 and .states == ["x1", "x2"] and .inputs == ["e"] and (.sample_time - 0.01 | fabs) < 1e-12 and
      .excitation.amplitude == 1 and .excitation.seed == 3 and .noise.std == 0.001 and .protocol == "consensus" and
      (.inner_coupling | length) == 40 and .inner_coupling[0] == [[0.5, 0.05], [0, 0]] and
      (.true_dynamics | length) == 40 and .true_dynamics[5].B == [[1], [0]] and (.true_dynamics[5].A | length) == 2' \
      "$tmp/logs/network.json" >/dev/null; then
    pass=$((pass + 1))
  else
    fail "network.json:"; jq -c '{agents, states, inputs, sample_time, excitation, noise, protocol, c0: .inner_coupling[0]}' "$tmp/logs/network.json"
  fi
  # The excitation column: RMS near the amplitude (20 s of 8 sines down to 0.2 rad/s: loosely).
  rms=$(awk -F, 'NR > 1 { s += $4 * $4; n++ } END { print sqrt(s / n) }' "$tmp/logs/agent_7.csv")
  awk -v r="$rms" 'BEGIN { exit !(r > 0.5 && r < 1.5) }' && pass=$((pass + 1)) || fail "logs: excitation RMS $rms"
  # Same seeds on one thread: the same files; without noise: states differ by noise of std 1e-3.
  OMP_NUM_THREADS=1 logs_run "$tmp/logs1" 1e-3 || fail "logs rerun"
  cmp -s "$tmp/logs/agent_7.csv" "$tmp/logs1/agent_7.csv" && cmp -s "$tmp/logs/network.json" "$tmp/logs1/network.json" &&
    pass=$((pass + 1)) || fail "logs differ between runs"
  logs_run "$tmp/logs0" 0 || fail "logs without noise"
  std=$(paste -d, "$tmp/logs/agent_7.csv" "$tmp/logs0/agent_7.csv" | awk -F, 'NR > 1 { d = $2 - $6; s += d * d; n++; if ($1 != $5 || $4 != $8) bad = 1 }
    END { print (bad ? -1 : sqrt(s / n)) }')
  awk -v s="$std" 'BEGIN { exit !(s > 0.8e-3 && s < 1.2e-3) }' && pass=$((pass + 1)) || fail "log noise std $std (-1: t or e changed)"
  # An existing folder is fine: the files are replaced.
  logs_run "$tmp/logs" 1e-3 && cmp -s "$tmp/logs/agent_7.csv" "$tmp/logs1/agent_7.csv" && pass=$((pass + 1)) || fail "logs into an existing folder"
else
  fail "logs run:"; cat "$tmp/err"
fi
# A compact population (RunPopulationControl, the LinearNetwork path): every agent's log although
# trajectories.csv keeps its summary.
if "$mfdc" control --scenario "$tmp/big.json" --graph ws:k=6,p=0.1 --dynamics true --gain 1,0 --t-end 0.2 --step 0.02 \
    --excitation 0.5 --logs "$tmp/biglogs" --out "$tmp/bigout" >"$tmp/stdout" 2>"$tmp/err"; then
  n_logs=$(find "$tmp/biglogs" -name 'agent_*.csv' | wc -l)
  rows=$(wc -l <"$tmp/biglogs/agent_29999.csv")
  lines=$(($(wc -l <"$tmp/biglogs/graph.csv") - 1))
  edges=$(jq .graph.edges "$tmp/bigout/metrics.json")
  if [ "$n_logs" -eq 30000 ] && [ "$rows" -eq 12 ] && [ "$lines" -eq $((2 * edges)) ] &&
      head -1 "$tmp/bigout/trajectories.csv" | grep -q '^t,disagreement.true,x1.mean.true' &&
      jq -e '.agents == 30000 and (.true_dynamics | length) == 30000 and .inner_coupling[29999] == [[1, 0], [0, 0]]' "$tmp/biglogs/network.json" >/dev/null; then
    pass=$((pass + 1))
  else
    fail "population logs: $n_logs logs, $rows lines, $lines arcs for $edges edges"
  fi
else
  fail "population logs run:"; cat "$tmp/err"
fi
check logs-without-excitation "--excitation" -- "$mfdc" control --scenario "$scenario" --logs "$tmp/out/logs" --out "$tmp/out"
grep -qF -- "--logs" "$tmp/err" && pass=$((pass + 1)) || fail "logs-without-excitation: the message does not name --logs"
check excitation-negative "--excitation -1" -- "$mfdc" control --scenario "$scenario" --excitation -1 --logs "$tmp/out/l" --out "$tmp/out"
check excitation-nan "--excitation nan" -- "$mfdc" control --scenario "$scenario" --excitation nan --out "$tmp/out"
check excitation-band "--excitation-band 3,1" -- "$mfdc" control --scenario "$scenario" --excitation 1 --excitation-band 3,1 --out "$tmp/out"
check log-noise "--log-noise -1" -- "$mfdc" control --scenario "$scenario" --excitation 1 --log-noise -1 --logs "$tmp/out/l" --out "$tmp/out"

echo "$pass passed, $fails failed"
[ "$fails" -eq 0 ]
