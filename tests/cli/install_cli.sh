#!/usr/bin/env bash
# `cmake --install` of the build tree this mfdc belongs to, into a temporary prefix that is then
# moved: the installed program finds its data under <prefix>/share/mfdc wherever the prefix
# ends up, and no default names the build or source tree.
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

echo "install: $pass passed, $fails failed"
[ "$fails" -eq 0 ]
