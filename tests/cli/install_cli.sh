#!/usr/bin/env bash
# `cmake --install` of the build tree this mfdc belongs to, into a temporary prefix that is then
# moved: the installed program finds its data under <prefix>/share/mfdc wherever the prefix
# ends up, no default names the build or source tree, and another CMake project builds against
# the installed libraries (tests/install).
set -u
mfdc="$1"
repo="$2"
source "$repo/tests/cli/cli_checks.bash"
build="$(cd "$(dirname "$mfdc")/.." && pwd)"

if ! cmake --install "$build" --prefix "$tmp/first" >"$tmp/install.log" 2>&1; then
  fail "cmake --install:"; cat "$tmp/install.log"; exit 1
fi
mv "$tmp/first" "$tmp/moved"
prefix="$tmp/moved"
[ -x "$prefix/bin/mfdc" ] && ok || fail "no $prefix/bin/mfdc"
[ -f "$prefix/share/mfdc/paper/scenario.json" ] && [ -f "$prefix/share/mfdc/tutorial/scenario.json" ] && ok ||
  fail "data not under $prefix/share/mfdc"

for cmd in paper scenario; do
  "$prefix/bin/mfdc" $cmd --help >"$tmp/help" 2>&1
  grep -qF "$prefix/share/mfdc/paper/scenario.json" "$tmp/help" && ok ||
    { fail "$cmd --help does not default to the installed data:"; cat "$tmp/help"; }
  if grep -qF -e "$build" -e "$repo/data" "$tmp/help"; then fail "$cmd --help names the build or source tree"; else ok; fi
done

# The installed program runs on its own data: the tutorial, and the defaults of scenario and paper.
cd "$tmp"
"$prefix/bin/mfdc" simulate --scenario "$prefix/share/mfdc/tutorial/scenario.json" --out logs >/dev/null &&
  "$prefix/bin/mfdc" identify logs/pump.csv --t-end 30 --out pump.json >/dev/null && ok || fail "simulate and identify"
"$prefix/bin/mfdc" scenario --agents 3 --out pop.json >/dev/null && grep -q '"population"' pop.json && ok ||
  fail "scenario with its default --base"
if "$prefix/bin/mfdc" paper --no-logs --t-control 5 --out paper >"$tmp/paper.log" 2>&1 && [ -s paper/table1.csv ]; then
  ok
else
  fail "paper from the installed data:"; tail -5 "$tmp/paper.log"
fi

# Another CMake project finds the moved installation, links mfdc::solvers and identifies the pump
# through the C++ API.
if cmake -S "$repo/tests/install" -B "$tmp/consumer" -DCMAKE_PREFIX_PATH="$prefix" -DCMAKE_BUILD_TYPE=Release \
     >"$tmp/consumer.log" 2>&1 && cmake --build "$tmp/consumer" >>"$tmp/consumer.log" 2>&1; then
  "$tmp/consumer/identify_one" logs/pump.csv 30 >"$tmp/equations" 2>&1
  printf 'dx1/dt = -0.3 x1 + 1.5 x2 + 1 u\ndx2/dt = -1.5 x1 - 0.2 x2\n' | diff - "$tmp/equations" >/dev/null && ok ||
    { fail "the consumer's model:"; cat "$tmp/equations"; }
else
  fail "a project using the installed package:"; tail -20 "$tmp/consumer.log"
fi

echo "install: $pass passed, $fails failed"
[ "$fails" -eq 0 ]
