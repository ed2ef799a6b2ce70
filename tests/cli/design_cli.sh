#!/usr/bin/env bash
# CLI tests of design and control --gains: a controller designed from identified models alone
# (logs -> batch -> design) is stable on the true agents with the decay rate design.json
# predicts; the gains file reproduces control's own design; edge lists name agents; RK4's step is
# checked against the closed loop; bad input is refused with one line and no output.
set -u
mfdc="$1"
root="$2"
source "$root/tests/cli/cli_checks.bash"
num() { jq -r "$2" "$1"; }
# within A B REL: |A - B| <= REL |B|
within() { awk -v a="$1" -v b="$2" -v r="$3" 'BEGIN { d = a - b; if (d < 0) d = -d; if (b < 0) b = -b; exit !(d <= r * b) }'; }

base="$root/tests/data/small_scenario.json"
"$mfdc" scenario --agents 12 --spread 0.3 --seed 4 --base "$base" --out "$tmp/pop.json" >/dev/null || fail "scenario"
jq '.noise = {"std": 0.001, "seed": 3}' "$tmp/pop.json" >"$tmp/noisy.json"
"$mfdc" simulate --scenario "$tmp/noisy.json" --out "$tmp/logs" >/dev/null || fail "simulate"
"$mfdc" batch "$tmp/logs" --out "$tmp/models" >/dev/null 2>&1 || fail "batch"

# From logs alone: design on the models, evaluate on the true agents.
if "$mfdc" design --models "$tmp/models" --graph ws:k=4,p=0.2 --seed 3 --out "$tmp/ctl" >"$tmp/stdout" 2>"$tmp/err"; then
  [ "$(num "$tmp/ctl/design.json" .status)" = verified ] && ok || fail "design: not verified"
  [ "$(num "$tmp/ctl/gains.json" '.agents | length')" = 12 ] && ok || fail "gains.json: not 12 agents"
  [ "$(num "$tmp/ctl/gains.json" '.agents[2].name')" = agent2 ] && ok || fail "gains.json: agents not in natural order"
  predicted=$(num "$tmp/ctl/design.json" .decay_rate)
  if "$mfdc" control --scenario "$tmp/pop.json" --gains "$tmp/ctl/gains.json" --dynamics true --t-end 40 \
    --out "$tmp/run" >"$tmp/stdout" 2>"$tmp/err"; then
    [ "$(num "$tmp/run/metrics.json" .closed_loop_stable)" = true ] && ok || fail "control --gains: not stable on the truth"
    fit=$(num "$tmp/run/metrics.json" .decay_rate_fit)
    within "$fit" "$predicted" 0.1 && ok || fail "decay rate fitted on the truth $fit, predicted $predicted (beyond 10 %)"
  else
    fail "control --gains: $(cat "$tmp/err")"
  fi
else
  fail "design: $(cat "$tmp/err")"
fi

# The gains file reproduces control's own design on the same models: the same closed loop on the
# true agents (its eigenvalues) to 1e-12.
"$mfdc" control --scenario "$tmp/pop.json" --models "$tmp/models" --graph ring --protocol tracking --leader 3 \
  --feedforward --t-end 5 --out "$tmp/direct" >/dev/null 2>&1 || fail "control --models"
"$mfdc" design --models "$tmp/models" --graph ring --protocol tracking --leader agent3 --feedforward \
  --out "$tmp/ff" >/dev/null 2>&1 || fail "design tracking"
"$mfdc" control --scenario "$tmp/pop.json" --gains "$tmp/ff/gains.json" --dynamics true --t-end 5 \
  --out "$tmp/replay" >/dev/null 2>&1 || fail "control --gains tracking"
a=$(num "$tmp/direct/metrics.json" .decay_rate_eig)
b=$(num "$tmp/replay/metrics.json" .decay_rate_eig)
within "$a" "$b" 1e-12 && ok || fail "round trip: decay rate $a (control) against $b (design -> control --gains)"
a=$(num "$tmp/direct/metrics.json" .tracking_error)
b=$(num "$tmp/replay/metrics.json" .tracking_error)
within "$a" "$b" 1e-9 && ok || fail "round trip: tracking error $a against $b"
# design.json's predicted offset with feedforward is zero on the models.
off=$(num "$tmp/ff/design.json" .steady_offset_max)
awk -v o="$off" 'BEGIN { exit !(o < 1e-9) }' && ok || fail "feedforward: predicted offset $off"

# graph.csv as control --logs writes it (every a_ij, so each edge both ways) reads back as the
# same graph: the same closed loop.
"$mfdc" control --scenario "$tmp/pop.json" --dynamics true --graph ws:k=4,p=0.2 --seed 5 --gain 1,0 --excitation 0.1 \
  --logs "$tmp/netlogs" --t-end 2 --out "$tmp/withlogs" >/dev/null 2>&1 || fail "control --logs"
"$mfdc" control --scenario "$tmp/pop.json" --dynamics true --graph "$tmp/netlogs/graph.csv" --gain 1,0 --t-end 2 \
  --out "$tmp/fromcsv" >/dev/null 2>"$tmp/err" || fail "control --graph graph.csv: $(cat "$tmp/err")"
a=$(num "$tmp/withlogs/metrics.json" .decay_rate_eig)
b=$(num "$tmp/fromcsv/metrics.json" .decay_rate_eig)
within "$b" "$a" 1e-12 && ok || fail "graph.csv round trip: decay rate $b against $a"

# The robust certificate: in every design.json; --design robust keeps only a design it certifies,
# and refuses when none holds at the confidence asked.
[ "$(num "$tmp/ctl/design.json" .certificate.robust.computed)" = true ] && ok || fail "design.json: no robust certificate"
if "$mfdc" design --models "$tmp/models" --graph ws:k=4,p=0.2 --seed 3 --design robust --confidence 3 --out "$tmp/robust" \
  >/dev/null 2>"$tmp/err"; then
  [ "$(num "$tmp/robust/design.json" .certificate.robust.holds)" = true ] && ok || fail "--design robust: certificate does not hold"
  largest=$(num "$tmp/robust/design.json" .certificate.robust.largest_confidence)
  awk -v k="$largest" 'BEGIN { exit !(k >= 3) }' && ok || fail "--design robust: largest confidence $largest below 3"
else
  fail "--design robust: $(cat "$tmp/err")"
fi
check "robust beyond reach" "no Riccati design" -- "$mfdc" design --models "$tmp/models" --graph ring --design robust \
  --confidence 1e9 --out "$tmp/none"

# An edge list naming agents.
printf 'from,to\nagent0,agent1\nagent1,agent2\nagent2,agent3\nagent3,agent4\nagent4,agent5\nagent5,agent6\nagent6,agent7\nagent7,agent8\nagent8,agent9\nagent9,agent10\nagent10,agent11\n' >"$tmp/chain.csv"
if "$mfdc" design --models "$tmp/models" --graph "$tmp/chain.csv" --out "$tmp/named" >/dev/null 2>&1; then
  [ "$(num "$tmp/named/gains.json" '.agents[11].neighbours[0].name')" = agent10 ] && ok || fail "edge list by names: neighbours"
else
  fail "design with an edge list of names"
fi

# RK4's step against the closed loop: a long step given is refused with one that works; without
# --step the step is shortened and the stable loop does not diverge.
check "rk4 step given" "give --step" -- "$mfdc" control --scenario "$tmp/pop.json" --dynamics true --graph complete --gain 400,0 \
  --step 0.01 --t-end 1 --out "$tmp/none"
if "$mfdc" control --scenario "$tmp/pop.json" --dynamics true --graph complete --gain 400,0 --t-end 1 --out "$tmp/stiff" \
  >"$tmp/stdout" 2>"$tmp/err"; then
  grep -q "rk4 step" "$tmp/err" && ok || fail "stiff loop: no note of the shorter step"
else
  fail "stiff loop with the default step: $(cat "$tmp/err")"
fi

# --dynamics learned: the summary figures come from the learned run (they were 0 before).
if "$mfdc" control --scenario "$tmp/pop.json" --models "$tmp/models" --dynamics learned --graph ring --t-end 30 \
  --out "$tmp/learned" >/dev/null 2>&1; then
  m="$tmp/learned/metrics.json"
  [ "$(num "$m" .metrics_from)" = learned ] && ok || fail "--dynamics learned: metrics_from $(num "$m" .metrics_from)"
  within "$(num "$m" .decay_rate_fit)" "$(num "$m" .decay_rate_eig_learned)" 0.2 && ok ||
    fail "--dynamics learned: decay fit $(num "$m" .decay_rate_fit), eigenvalues $(num "$m" .decay_rate_eig_learned)"
  awk -v e="$(num "$m" .control_effort)" 'BEGIN { exit !(e > 0) }' && ok || fail "--dynamics learned: no control effort"
else
  fail "control --dynamics learned"
fi

# Refusals: one line, exit 1, nothing written.
mkdir -p "$tmp/mixed" "$tmp/noinput"
cp "$tmp/models/agent0.json" "$tmp/models/agent1.json" "$tmp/mixed/"
jq '.states = ["x1", "x2", "x3"] | .terms = ["x1", "x2", "x3", "u"] | .coefficients.x3 = {"x3": -1}' \
  "$tmp/models/agent2.json" >"$tmp/mixed/agent2.json"
check "different state counts" "one shape" -- "$mfdc" design --models "$tmp/mixed" --graph ring --out "$tmp/none"
cp "$tmp/models/agent0.json" "$tmp/noinput/"
jq '.inputs = [] | .terms = ["x1", "x2"] | del(.coefficients.x1.u)' "$tmp/models/agent1.json" >"$tmp/noinput/agent1.json"
check "a model without input" "no input" -- "$mfdc" design --models "$tmp/noinput" --graph ring --out "$tmp/none"
check "unknown leader" "--leader ghost: not an agent" -- "$mfdc" design --models "$tmp/models" --protocol tracking --leader ghost \
  --out "$tmp/none"
printf 'from,to\nagent0,ghost\n' >"$tmp/ghost.csv"
check "graph naming an unknown agent" "ghost" -- "$mfdc" design --models "$tmp/models" --graph "$tmp/ghost.csv" --out "$tmp/none"
check "no models" "no model files" -- "$mfdc" design --models "$tmp/logs" --out "$tmp/none"
check "gains with --graph" "--graph with --gains" -- "$mfdc" control --scenario "$tmp/pop.json" --gains "$tmp/ff/gains.json" \
  --graph ring --out "$tmp/none"
jq '.agents[0].name = "nobody"' "$tmp/ff/gains.json" >"$tmp/bad_gains.json"
check "gains for other agents" "not an agent of the scenario" -- "$mfdc" control --scenario "$tmp/pop.json" \
  --gains "$tmp/bad_gains.json" --dynamics true --out "$tmp/none"

jq '.agents[0].neighbours[0].weight = 2' "$tmp/ff/gains.json" >"$tmp/asymmetric.json"
check "undirected neighbours that disagree" "an undirected graph has one" -- "$mfdc" control --scenario "$tmp/pop.json" \
  --gains "$tmp/asymmetric.json" --dynamics true --out "$tmp/none"

echo "$pass passed, $fails failed"
[ "$fails" -eq 0 ]
