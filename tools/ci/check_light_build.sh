#!/usr/bin/env bash
# The two-binary install (tools/install.sh) checked end to end: the light
# `beltgrasp` links no libtorch, prints the same config and evaluates a
# policy to the same report as the torch build, hands a torch command to the
# torch build, refuses clearly when that is missing, and its start-up figures
# are printed (`bench startup`; figures, not asserted).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
prefix="$(mktemp -d)"
trap 'rm -rf "$prefix"' EXIT
bash tools/install.sh "$prefix" >/dev/null
light="$prefix/bin/beltgrasp" torch="$prefix/bin/beltgrasp-torch"
fail() { echo "check_light_build: $*" >&2; exit 1; }
# (ldd's output captured first: grep -q would close the pipe early.)
light_libs="$(ldd "$light")" torch_libs="$(ldd "$torch")"
if grep -q libtorch <<<"$light_libs"; then fail "the light beltgrasp links libtorch"; fi
grep -q libtorch_cpu <<<"$torch_libs" || fail "beltgrasp-torch does not link libtorch"
[ "$("$light" config)" == "$("$torch" config)" ] || fail "the two builds print different configs"
report() { "$1" --seed 5 eval --checkpoint models/stage1 --episodes 3 --json | python3 -c \
    'import json, sys; d = json.load(sys.stdin); d.pop("wall_s"); print(json.dumps(d, sort_keys=True))'; }
[ "$(report "$light")" == "$(report "$torch")" ] || fail "the two builds evaluate models/stage1 differently"
ppo="$("$light" bench ppo --updates 2 --json)"
grep -q '"bench":"ppo"' <<<"$ppo" || fail "bench ppo was not handed to the torch build"
mv "$torch" "$torch.away"
if out="$("$light" train --total-steps 1 2>&1)"; then fail "train ran without the torch build"; fi
grep -q "beltgrasp-torch is not there" <<<"$out" || fail "unclear error without the torch build: $out"
mv "$torch.away" "$torch"
"$light" bench startup --runs 3 --json
echo "check_light_build: ok"
