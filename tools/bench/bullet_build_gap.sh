#!/bin/bash
# Where the pure engine step loses to PyBullet's wheel (issue: the Debian-build gap): rebuilds
# Debian's own Bullet source (bullet 3.24+dfsg, its patches applied) with the flags of
# debian/rules and with changed ones, then times `beltgrasp bench physics --hold-once` on each
# build (LD_LIBRARY_PATH; the binary and the shim are the same), on Debian's installed library
# and, when pybullet is installed, tools/reference/bench_pybullet.py, interleaved round by round.
# Prints one JSON line: each variant's median us per step and its runs.
#
# Usage: tools/bench/bullet_build_gap.sh [--rounds N] [--work DIR] [--variants deb,nsi,o3]
#   deb  Debian's flags (dpkg-buildflags with hardening=+all, CMake RelWithDebInfo: -O2 -g)
#   nsi  the same with -fno-semantic-interposition
#   o3   -O3 (CMake Release) with -fno-semantic-interposition
# Needs cmake and a deb-src line for Debian's main archive (added if missing); the builds
# take about 10 minutes each on 2 cores. Bullet itself stays Debian's package: these builds
# only measure what the difference would take.
set -euo pipefail
rounds=6
work=/tmp/bullet-build-gap
variants=deb,nsi,o3
while [ $# -gt 0 ]; do
  case "$1" in
    --rounds) rounds="$2"; shift 2 ;;
    --work) work="$2"; shift 2 ;;
    --variants) variants="$2"; shift 2 ;;
    *) echo "bullet_build_gap: unknown argument $1" >&2; exit 2 ;;
  esac
done
root="$(cd "$(dirname "$0")/../.." && pwd)"
bin="$root/target/release/beltgrasp"
[ -x "$bin" ] || { echo "bullet_build_gap: $bin missing: cargo build --release" >&2; exit 1; }
command -v cmake > /dev/null || apt-get install -y -qq cmake > /dev/null
mkdir -p "$work"
src=$(ls -d "$work"/bullet-3.24* 2> /dev/null | head -1 || true)
if [ -z "$src" ]; then
  if ! grep -rqs "deb-src" /etc/apt/sources.list /etc/apt/sources.list.d/; then
    printf 'Types: deb-src\nURIs: http://deb.debian.org/debian\nSuites: bookworm\nComponents: main\nSigned-By: /usr/share/keyrings/debian-archive-keyring.gpg\n' \
      > /etc/apt/sources.list.d/beltgrasp-src.sources
    apt-get update -qq
  fi
  (cd "$work" && apt-get source -qq bullet > /dev/null 2>&1)
  src=$(ls -d "$work"/bullet-3.24* | head -1)
fi
base="-g -ffile-prefix-map=$work=. -fstack-protector-strong -Wformat -Werror=format-security"
for v in ${variants//,/ }; do
  out="$work/b-$v"
  [ -f "$out/src/BulletDynamics/libBulletDynamics-float64.so" ] && continue
  case $v in
    deb) flags="$base -O2"; type=RelWithDebInfo ;;
    nsi) flags="$base -O2 -fno-semantic-interposition"; type=RelWithDebInfo ;;
    o3) flags="$base -fno-semantic-interposition"; type=Release ;;
    *) echo "bullet_build_gap: unknown variant $v (deb, nsi, o3)" >&2; exit 2 ;;
  esac
  mkdir -p "$out"
  CXXFLAGS="$flags" CFLAGS="$flags" LDFLAGS="-Wl,-z,relro -Wl,-z,now" cmake -S "$src" -B "$out" \
    -DUSE_DOUBLE_PRECISION=on -DBUILD_SHARED_LIBS=on -DBUILD_EXTRAS=off -DBUILD_BULLET2_DEMOS=off \
    -DBUILD_OPENGL3_DEMOS=off -DBUILD_CPU_DEMOS=off -DBUILD_UNIT_TESTS=off -DBUILD_PYBULLET=off \
    -DCMAKE_BUILD_TYPE=$type > "$out/cmake.log" 2>&1
  make -C "$out" -j"$(nproc)" LinearMath-float64 BulletCollision-float64 BulletDynamics-float64 > "$out/make.log" 2>&1
done
arms="debian ${variants//,/ }"
python3 -c "import pybullet" 2> /dev/null && arms="$arms pybullet"
results="$work/runs.txt"
: > "$results"
for r in $(seq "$rounds"); do
  for v in $arms; do
    case $v in
      debian) line=$("$bin" bench physics --hold-once --json --runs 7 --steps 10000) ;;
      pybullet) line=$(python3 "$root/tools/reference/bench_pybullet.py" --runs 7 --steps 10000 2> /dev/null) ;;
      *) d="$work/b-$v/src"
         line=$(LD_LIBRARY_PATH="$d/BulletDynamics:$d/BulletCollision:$d/LinearMath" "$bin" bench physics --hold-once --json --runs 7 --steps 10000) ;;
    esac
    echo "$v $(python3 -c 'import json,sys; print(json.loads(sys.argv[1])["us_per_step"])' "$line")" >> "$results"
  done
done
python3 - "$results" "$rounds" << 'EOF'
import collections, json, statistics, subprocess, sys
runs = collections.defaultdict(list)
for line in open(sys.argv[1]):
    arm, us = line.split()
    runs[arm].append(round(float(us), 2))
cpu = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
model = next((l.split(":", 1)[1].strip() for l in cpu.splitlines() if l.startswith("Model name")), None)
print(json.dumps({"bench": "bullet_build_gap", "rounds": int(sys.argv[2]), "cpu": model,
                  "us_per_step_median": {a: statistics.median(v) for a, v in runs.items()},
                  "us_per_step_runs": runs}))
EOF
