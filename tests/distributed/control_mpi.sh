#!/usr/bin/env bash
# `mfdc control` over 2 MPI ranks against the same command in one process: a population of 500
# agents on a small world under consensus with a given gain. With rk4 the summary statistics in
# trajectories.csv agree to the 10 digits the file keeps, with dp45 (global error norm) far
# inside the tolerance; metrics.json reports the MPI figures;
# what the distributed run does not support is refused with one line on stderr and exit code 1.
#   bash control_mpi.sh <mfdc> <repo> <mpiexec> <mpiexec flags...>
set -u
mfdc="$1"
root="$2"
mpiexec="$3"
shift 3
mpi=("$mpiexec" -n 2 --quiet "$@")
source "$root/tests/cli/cli_checks.bash"

"$mfdc" scenario --agents 500 --spread 0.3 --seed 5 --base "$root/tests/data/small_scenario.json" --out "$tmp/pop.json" >/dev/null ||
  fail "scenario"
run=(control --scenario "$tmp/pop.json" --graph ws:k=6,p=0.1 --seed 2 --gain 0.3,0.1 --dynamics true --integrator rk4
     --t-end 2 --step 1e-3 --every 50 --trajectories summary)
"$mfdc" "${run[@]}" --out "$tmp/single" >"$tmp/single.out" 2>"$tmp/single.err" || { fail "single process:"; cat "$tmp/single.err"; }
"${mpi[@]}" "$mfdc" "${run[@]}" --out "$tmp/mpi" >"$tmp/mpi.out" 2>"$tmp/mpi.err" || { fail "2 ranks:"; cat "$tmp/mpi.err"; }

a="$tmp/single/trajectories.csv"
b="$tmp/mpi/trajectories.csv"
if [ -f "$a" ] && [ -f "$b" ]; then
  if [ "$(head -1 "$a")" != "$(head -1 "$b")" ]; then fail "headers differ: $(head -1 "$a") vs $(head -1 "$b")"; else ok; fi
  if [ "$(wc -l <"$a")" -ne 42 ] || [ "$(wc -l <"$b")" -ne 42 ]; then
    fail "rows: $(wc -l <"$a") and $(wc -l <"$b"), expected 42 (header, t = 0 and every 50th of 2000 steps)"
  else
    ok
  fi
  # Every value, the final row's summary statistics included, equal to the file's 10 digits
  # (a relative 1e-9 allows a last-digit rounding flip).
  worst=$(paste -d, "$a" "$b" | awk -F, 'NR > 1 { h = NF / 2; for (c = 1; c <= h; ++c) { x = $c; y = $(c + h);
      d = x - y; if (d < 0) d = -d; s = (x < 0 ? -x : x); if (s < 1e-300) s = 1e-300; if (d / s > w) w = d / s } }
      END { printf "%.3g", w + 0 }')
  awk -v w="$worst" 'BEGIN { exit !(w <= 1e-9) }' && ok || fail "2 ranks vs single process: max relative difference $worst"
  last_a=$(tail -1 "$a")
  last_b=$(tail -1 "$b")
  [ "$last_a" = "$last_b" ] && ok || echo "note: final rows differ in the last digit: $last_a / $last_b"
else
  fail "trajectories.csv missing"
fi
m="$tmp/mpi/metrics.json"
if [ -f "$m" ]; then
  for key in ranks cut_edges halo_bytes_per_exchange halo_bytes_per_step state_bytes halo_fraction verify disagreement_ratio decay_rate_fit control_effort; do
    grep -q "\"$key\":" "$m" && ok || fail "metrics.json lacks $key"
  done
  grep -q '"ranks": 2' "$m" && ok || fail "metrics.json: ranks is not 2"
  grep -q '"state_bytes": 8000' "$m" && ok || fail "metrics.json: state_bytes is not 500 x 2 x 8"
  grep -q '"available": false' "$m" && ok || fail "metrics.json: verify not reported unavailable"
  # The halo carries K x_j, one value per agent; rk4 exchanges it 4 times per step.
  grep -q '"halo_values_per_agent": 1' "$m" && ok || fail "metrics.json: halo_values_per_agent is not 1"
  grep -q '"exchanges_per_step": 4' "$m" && ok || fail "metrics.json: exchanges_per_step is not 4"
fi
# Adaptive integrators over the ranks: the error norm (dp45) or the stopping norm (taylor) is
# global, so both runs take the same steps; the final rows agree far inside the tolerance.
# adaptive NAME MIN_ROWS MAX_DIFF EXCHANGES_TEST ARGS...: one process and 2 ranks.
adaptive() {
  local name="$1" rows="$2" tol="$3" exchanges="$4"
  shift 4
  "$mfdc" "$@" --out "$tmp/${name}_single" >/dev/null 2>"$tmp/${name}_single.err" || { fail "$name single:"; cat "$tmp/${name}_single.err"; }
  "${mpi[@]}" "$mfdc" "$@" --out "$tmp/${name}_mpi" >"$tmp/${name}_mpi.out" 2>"$tmp/${name}_mpi.err" || { fail "$name 2 ranks:"; cat "$tmp/${name}_mpi.err"; }
  local a="$tmp/${name}_single/trajectories.csv" b="$tmp/${name}_mpi/trajectories.csv"
  if [ ! -f "$a" ] || [ ! -f "$b" ]; then fail "$name trajectories.csv missing"; return; fi
  [ "$(wc -l <"$a")" -eq "$(wc -l <"$b")" ] && [ "$(wc -l <"$a")" -gt "$rows" ] && ok ||
    fail "$name rows: $(wc -l <"$a") single, $(wc -l <"$b") over 2 ranks"
  local worst
  worst=$(paste -d, <(tail -1 "$a") <(tail -1 "$b") | awk -F, '{ h = NF / 2; for (c = 2; c <= h; ++c) {
      d = $c - $(c + h); if (d < 0) d = -d; s = $c < 0 ? -$c : $c; if (d > w) w = d; if (s > m) m = s } }
      END { printf "%.3g", w / m }')
  awk -v w="$worst" -v t="$tol" 'BEGIN { exit !(w <= t) }' && ok || fail "$name: final rows differ by $worst (relative to the largest value)"
  jq -e "$exchanges" "$tmp/${name}_mpi/metrics.json" >/dev/null && ok ||
    fail "$name metrics.json: $(jq -c '{e: .mpi.exchanges_per_step, m: .simulation.true.message}' "$tmp/${name}_mpi/metrics.json")"
}
adaptive dp45 10 1e-8 '.mpi.exchanges_per_step == 6' control --scenario "$tmp/pop.json" --graph ws:k=6,p=0.1 --seed 2 \
  --gain 0.3,0.1 --dynamics true --integrator dp45 --rtol 1e-8 --atol 1e-11 --t-end 2 --every 1 --trajectories summary
# Taylor: exchanges per step is the mean number of terms.
adaptive taylor 20 1e-10 '.mpi.exchanges_per_step > 1 and (.simulation.true.message | test("^taylor: "))' control \
  --scenario "$tmp/pop.json" --graph ws:k=6,p=0.1 --seed 2 --gain 0.3,0.1 --dynamics true --integrator taylor --rtol 1e-8 \
  --atol 1e-11 --t-end 2 --max-step 0.1 --trajectories summary

# The Riccati design over the ranks (lambda_2 on rank 0, each agent's gain on its rank; then
# with one gain from the mean agent): the same design and trajectories as one process.
for extra in "" "--common-gain"; do
  rd=(control --scenario "$tmp/pop.json" --graph ws:k=6,p=0.1 --seed 2 --dynamics true --t-end 1 --step 1e-3 --every 100
      --trajectories summary $extra)
  "$mfdc" "${rd[@]}" --out "$tmp/rd_single" >/dev/null 2>"$tmp/rd.err" || { fail "riccati $extra single:"; cat "$tmp/rd.err"; }
  "${mpi[@]}" "$mfdc" "${rd[@]}" --out "$tmp/rd_mpi" >/dev/null 2>"$tmp/rd.err" || { fail "riccati $extra 2 ranks:"; cat "$tmp/rd.err"; }
  [ "$(tail -1 "$tmp/rd_single/trajectories.csv")" = "$(tail -1 "$tmp/rd_mpi/trajectories.csv")" ] && ok ||
    fail "riccati $extra: final rows differ: $(tail -1 "$tmp/rd_single/trajectories.csv") / $(tail -1 "$tmp/rd_mpi/trajectories.csv")"
  # Over ranks there is no closed-loop check, so the design condition is not claimed.
  [ "$(jq -r .design_condition_met "$tmp/rd_mpi/metrics.json")" = null ] && ok ||
    fail "riccati $extra: design_condition_met over 2 ranks is $(jq -r .design_condition_met "$tmp/rd_mpi/metrics.json"), expected null"
  for key in graph_eigenvalue margin; do
    a=$(jq -r ".$key" "$tmp/rd_single/metrics.json")
    b=$(jq -r ".$key" "$tmp/rd_mpi/metrics.json")
    awk -v a="$a" -v b="$b" 'BEGIN { if (a == b) exit 0; d = a - b; if (d < 0) d = -d; exit !(d <= 1e-12 * (a < 0 ? -a : a)) }' && ok ||
      fail "riccati $extra: $key $a single, $b over 2 ranks"
  done
done

# Rank 0 alone prints.
[ "$(grep -c '^wrote ' "$tmp/mpi.out")" -eq 1 ] && ok || { fail "2 ranks: expected one 'wrote' line:"; cat "$tmp/mpi.out"; }

# Refusals: one line from rank 0, exit code 1 on every rank, nothing written.
base=(control --scenario "$tmp/pop.json" --graph ws:k=6,p=0.1 --gain 0.3,0.1 --t-end 0.1 --out "$tmp/none")
check both "--dynamics both" -- "${mpi[@]}" "$mfdc" "${base[@]}" --dynamics both
check design "--design paper16" -- "${mpi[@]}" "$mfdc" control --scenario "$tmp/pop.json" --dynamics true --design paper16 \
  --t-end 0.1 --out "$tmp/none"
check tracking "--protocol tracking" -- "${mpi[@]}" "$mfdc" "${base[@]}" --dynamics true --protocol tracking
check all "--trajectories all" -- "${mpi[@]}" "$mfdc" "${base[@]}" --dynamics true --trajectories all
check excitation "--excitation" -- "${mpi[@]}" "$mfdc" "${base[@]}" --dynamics true --excitation 0.1
check explicit "explicit agents" -- "${mpi[@]}" "$mfdc" control --scenario "$root/tests/data/small_scenario.json" --dynamics true \
  --gain 0.3,0.1 --t-end 0.1 --out "$tmp/none"
"$mfdc" scenario --agents 1 --base "$root/tests/data/small_scenario.json" --out "$tmp/one.json" >/dev/null || fail "scenario 1"
check ranks "2 ranks for 1 agents" -- "${mpi[@]}" "$mfdc" control --scenario "$tmp/one.json" --graph path --dynamics true \
  --gain 0.3,0.1 --t-end 0.1 --out "$tmp/none"

echo "control_mpi: $pass passed, $fails failed"
[ "$fails" -eq 0 ]
