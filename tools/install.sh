#!/usr/bin/env bash
# Installs the CLI as two binaries into PREFIX/bin (default /usr/local):
#   beltgrasp        built without the `torch` feature: loads no libtorch and
#                    starts in milliseconds; runs config, demo, render,
#                    gen-dataset, eval with oracle or noise-model perception,
#                    eval scripted and the simulator's benches itself;
#   beltgrasp-torch  the default build (everything), to which the first hands
#                    the commands that need libtorch (train, detect,
#                    train-detector, calibrate, eval --perception full,
#                    bench env / ppo / perception), with the same arguments.
# Run tools/setup.sh first. Leaves target/release/beltgrasp the default build.
set -euo pipefail
prefix="${1:-/usr/local}"
cd "$(dirname "${BASH_SOURCE[0]}")/.."
mkdir -p "$prefix/bin"
cargo build --release --no-default-features --bin beltgrasp
install -m 755 target/release/beltgrasp "$prefix/bin/.beltgrasp.tmp-$$"
cargo build --release --bin beltgrasp
install -m 755 target/release/beltgrasp "$prefix/bin/.beltgrasp-torch.tmp-$$"
# Renamed into place: a reader never sees a half-copied binary.
mv -f "$prefix/bin/.beltgrasp-torch.tmp-$$" "$prefix/bin/beltgrasp-torch"
mv -f "$prefix/bin/.beltgrasp.tmp-$$" "$prefix/bin/beltgrasp"
echo "installed $prefix/bin/beltgrasp and $prefix/bin/beltgrasp-torch"
