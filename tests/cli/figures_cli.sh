#!/usr/bin/env bash
# CLI tests of the figures: validate --plot and paper write a PNG and an SVG beside it; the SVG
# shows names literally (an underscore is not a subscript), the error of the learned model on its
# own log-scale panel, the end of the training data and the tracking reference.
set -u
mfdc="$1"
root="$2"
source "$root/tests/cli/cli_checks.bash"
command -v gnuplot >/dev/null || { echo "figures: gnuplot is not installed"; exit 1; }

"$mfdc" simulate --scenario "$root/data/paper/scenario.json" --out "$tmp/logs" >/dev/null || fail "simulate"
# States named with underscores, which gnuplot's enhanced text would draw as subscripts.
sed '1s/.*/t,pos_x,vel_x,u/' "$tmp/logs/osc1.csv" >"$tmp/pos_x.csv"
"$mfdc" identify "$tmp/pos_x.csv" --t-end 25 --out "$tmp/pos_x.json" >/dev/null 2>&1 || fail "identify"
if "$mfdc" validate "$tmp/pos_x.json" "$tmp/pos_x.csv" --plot "$tmp/fig/pos_x.png" >"$tmp/validate.out" 2>&1; then
  [ -s "$tmp/fig/pos_x.png" ] && [ -s "$tmp/fig/pos_x.svg" ] && ok || fail "validate --plot: PNG and SVG: $(ls "$tmp/fig")"
  grep -q "pos_x.svg" "$tmp/validate.out" && ok || fail "validate does not name the SVG: $(cat "$tmp/validate.out")"
  # Literal text: the name as one run of characters, not split into a subscript.
  grep -q ">pos_x<" "$tmp/fig/pos_x.svg" && ok || fail "the SVG does not show 'pos_x' literally"
  grep -q "|measured - learned|" "$tmp/fig/pos_x.svg" && ok || fail "no error panel in the validate figure"
  # The model records its --t-end; the figure marks it.
  grep -q "training | validation" "$tmp/fig/pos_x.svg" && ok || fail "validate does not mark the end of the training data"
  ls "$tmp/fig" | grep -q "tmp" && fail "temporaries left: $(ls "$tmp/fig")" || ok
else
  fail "validate --plot:"; cat "$tmp/validate.out"
fi

if "$mfdc" paper --no-logs --t-control 5 --out "$tmp/paper" >"$tmp/paper.out" 2>&1; then
  for f in fig1 fig3; do
    [ -s "$tmp/paper/$f.png" ] && [ -s "$tmp/paper/$f.svg" ] && ok || fail "paper: $f.png and $f.svg"
  done
  grep -q "training | validation" "$tmp/paper/fig1.svg" && ok || fail "fig1 does not mark the end of the training data"
  grep -q "|learned - true|" "$tmp/paper/fig1.svg" && ok || fail "fig1 has no error panel"
  grep -q "reference x_0 = 1" "$tmp/paper/fig3.svg" && ok || fail "fig3 has no reference line"
else
  fail "paper:"; tail -5 "$tmp/paper.out"
fi

echo "figures: $pass passed, $fails failed"
[ "$fails" -eq 0 ]
