#!/usr/bin/env bash
# CLI tests of scenario and control: a population reaches consensus with the decay rate its
# closed-loop eigenvalues predict, tracking with feedforward holds the reference, and bad input
# (a disconnected graph, an unknown node, mismatched models, bad options) is refused with one
# line, exit code 1 and no output.
set -u
mfdc="$1"
root="$2"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
fails=0
pass=0
fail() { echo "FAIL $*"; fails=$((fails + 1)); }
check() {  # check NAME EXPECTED_SUBSTRING -- command...
  local name="$1" want="$2"
  shift 3
  rm -rf "$tmp/out"
  "$@" >"$tmp/stdout" 2>"$tmp/err"
  local rc=$?
  if [ "$rc" -ne 1 ]; then fail "$name: exit code $rc, expected 1"; return; fi
  if ! grep -qF -- "$want" "$tmp/err"; then fail "$name: stderr lacks '$want':"; cat "$tmp/err"; return; fi
  if [ "$(grep -vc '^mfdc: note' "$tmp/err")" -ne 1 ]; then fail "$name: expected a one-line message:"; cat "$tmp/err"; return; fi
  if [ -e "$tmp/out" ]; then fail "$name: output was written"; return; fi
  pass=$((pass + 1))
}
json_number() { grep "\"$2\":" "$1" | head -1 | sed 's/.*: *\([-0-9.eE+]*\).*/\1/'; }

scenario="$root/tests/data/small_scenario.json"
"$mfdc" scenario --agents 40 --spread 0.3 --seed 5 --base "$scenario" --out "$tmp/pop.json" >/dev/null || fail "scenario"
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
check step "step = 0" -- "$mfdc" control --scenario "$scenario" --step 0 --out "$tmp/out"
check agents "--agents 0" -- "$mfdc" scenario --agents 0 --out "$tmp/out"

check integrator "--integrator rk5" -- "$mfdc" control --scenario "$scenario" --integrator rk5 --out "$tmp/out"
check rtol "rtol = 2" -- "$mfdc" control --scenario "$scenario" --integrator dp45 --rtol 2 --out "$tmp/out"
check trajectories "--trajectories some" -- "$mfdc" control --scenario "$scenario" --trajectories some --out "$tmp/out"
jq '.agents[0] = {"name": "d1", "model": "duffing", "x0": [0.5, 0]}' "$scenario" >"$tmp/duffing.json"
check nonlinear-true "--dynamics true designs on the true models" -- "$mfdc" control --scenario "$tmp/duffing.json" --dynamics true --out "$tmp/out"

# A compact population above the expansion limit: small on disk, runs with --dynamics true only,
# records summary statistics; Dormand-Prince and RK4 agree on its final mean.
"$mfdc" scenario --agents 30000 --spread 0.3 --seed 2 --base "$scenario" --out "$tmp/big.json" >/dev/null || fail "scenario 30000"
size=$(wc -c <"$tmp/big.json")
if [ "$size" -gt 4096 ]; then fail "a 30000-agent population takes $size bytes"; else pass=$((pass + 1)); fi
check population-learned "--dynamics true" -- "$mfdc" control --scenario "$tmp/big.json" --graph ws:k=6,p=0.1 --out "$tmp/out"
for integ in rk4 dp45; do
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

echo "$pass passed, $fails failed"
[ "$fails" -eq 0 ]
