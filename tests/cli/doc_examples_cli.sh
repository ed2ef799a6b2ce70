#!/usr/bin/env bash
# The documentation's shell examples run as written (scripts/doc-examples on README.md and
# docs/*.md), and the runner itself reports a failing block by file and line and skips the
# blocks marked <!-- not run -->; and the tutorial shows the model identify prints.
set -u
mfdc="$1"
repo="$2"
source "$repo/tests/cli/cli_checks.bash"
runner="$repo/scripts/doc-examples"

cat >"$tmp/fake.md" <<'EOF'
# A page

```sh
echo first > one.txt
```

<!-- not run -->

```sh
touch skipped.txt
```

```text
this is not a shell block
```

```sh
test -s one.txt
false
```
EOF
bash "$runner" --mfdc "$mfdc" "$tmp/fake.md" >"$tmp/out" 2>&1
rc=$?
[ "$rc" -eq 1 ] || fail "a failing block: exit code $rc, expected 1"
grep -q "fake.md:17: example failed (exit code 1)" "$tmp/out" || { fail "the failing block is not named by file and line:"; cat "$tmp/out"; }
grep -q "^ok .*fake.md:3 " "$tmp/out" || { fail "the first block did not run:"; cat "$tmp/out"; }
grep -q "1 of 2 examples ran" "$tmp/out" || { fail "the not-run block or the text block was counted:"; cat "$tmp/out"; }
ok

printf '```sh\nsleep 5\n```\n' >"$tmp/slow.md"
bash "$runner" --mfdc "$mfdc" --timeout 1 "$tmp/slow.md" >"$tmp/out" 2>&1
grep -q "slow.md:1: example failed (no result within 1 s)" "$tmp/out" || { fail "the time bound:"; cat "$tmp/out"; }
ok

# The tutorial shows the equations identify prints for its example log, as printed.
"$mfdc" simulate --scenario "$repo/data/tutorial/scenario.json" --out "$tmp/tutorial" >/dev/null 2>&1
"$mfdc" identify "$tmp/tutorial/pump.csv" --t-end 30 --out "$tmp/tutorial/pump.json" >"$tmp/equations" 2>&1
if [ "$(grep -c "^dx" "$tmp/equations")" -ne 2 ]; then
  fail "identify of the tutorial's log:"; cat "$tmp/equations"
elif grep "^dx" "$tmp/equations" | grep -vxFf "$repo/README.md" | grep -q .; then
  fail "README.md does not show the tutorial's model as identify prints it:"; cat "$tmp/equations"
else
  ok
fi

# The real documentation.
if bash "$runner" --mfdc "$mfdc" >"$tmp/docs" 2>&1; then
  ok
else
  fail "documentation examples:"
  cat "$tmp/docs"
fi
grep "^ok \|doc-examples:" "$tmp/docs"

echo "doc examples: $pass passed, $fails failed"
[ "$fails" -eq 0 ]
