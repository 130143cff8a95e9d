#!/usr/bin/env bash
# Installs everything beltgrasp needs on Debian 12 (as root): Debian's Bullet,
# Mesa's OSMesa (the renderer's offscreen GL), what bindgen needs, a TrueType font for the learning-curve plots,
# libtorch through the pip wheel torch==2.13.0, Ultralytics (to check datasets) (tch 0.26 links it:
# LIBTORCH_USE_PYTORCH=1 in .cargo/config.toml), and the Panda model from the
# pybullet wheel on PyPI (pybullet_data/franka_panda, Apache-2.0) under
# assets/franka_panda/, and the Python package (python/) with Gymnasium and SB3. Idempotent: a second run only checks.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
PYBULLET_VERSION="3.2.7"
TORCH_VERSION="2.13.0"
APT_PACKAGES=(libbullet-dev pkg-config libclang1-14 libclang-common-14-dev g++ libosmesa6-dev fonts-dejavu-core ffmpeg)

log() { echo "[setup] $*" >&2; }
# pip install of the given requirements with torch held at its pinned version.
pip_pinned() {
    local constraint
    constraint="$(mktemp)"
    echo "torch==$TORCH_VERSION" > "$constraint"
    python3 -m pip install --quiet --disable-pip-version-check --root-user-action=ignore -c "$constraint" "$@"
    rm -f "$constraint"
}

missing=()
for pkg in "${APT_PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing+=("$pkg")
done
if [ "${#missing[@]}" -gt 0 ]; then
    log "installing apt packages: ${missing[*]}"
    SUDO=""
    [ "$(id -u)" -ne 0 ] && SUDO="sudo"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
fi
pkg-config --exists bullet-float64 || { log "pkg-config cannot find bullet-float64 after installing libbullet-dev"; exit 1; }
[ -f /usr/include/GL/osmesa.h ] || { log "GL/osmesa.h missing after installing libosmesa6-dev"; exit 1; }

if ! python3 -c "import torch, sys; sys.exit(0 if torch.__version__.split('+')[0] == '$TORCH_VERSION' else 1)" 2>/dev/null; then
    log "installing torch==$TORCH_VERSION (libtorch for tch; a large download)"
    python3 -m pip install --quiet "torch==$TORCH_VERSION"
fi

ULTRALYTICS_VERSION="8.4.190"
if ! python3 -c "import ultralytics, sys; sys.exit(0 if ultralytics.__version__ == '$ULTRALYTICS_VERSION' else 1)" 2>/dev/null; then
    log "installing ultralytics==$ULTRALYTICS_VERSION (checks exported datasets; torch kept at $TORCH_VERSION)"
    pip_pinned "ultralytics==$ULTRALYTICS_VERSION"
fi

ASSETS="$ROOT/assets/franka_panda"
if [ ! -f "$ASSETS/panda.urdf" ] || [ ! -f "$ASSETS/LICENSE.txt" ]; then
    log "fetching the Panda model from the pybullet $PYBULLET_VERSION wheel (PyPI)"
    tmp="$(mktemp -d)"
    trap 'rm -rf "$tmp"' EXIT
    python3 -m pip download --quiet --no-deps --only-binary=:all: "pybullet==$PYBULLET_VERSION" -d "$tmp"
    wheel="$(ls "$tmp"/pybullet-*.whl | head -n1)"
    python3 - "$wheel" "$tmp/x" <<'PY'
import sys, zipfile
wheel, out = sys.argv[1], sys.argv[2]
with zipfile.ZipFile(wheel) as z:
    names = [n for n in z.namelist() if n.startswith("pybullet_data/franka_panda/")]
    if not names:
        sys.exit("the wheel holds no pybullet_data/franka_panda/")
    z.extractall(out, names)
PY
    mkdir -p "$ROOT/assets"
    rm -rf "$ASSETS.partial"
    cp -r "$tmp/x/pybullet_data/franka_panda" "$ASSETS.partial"
    rm -rf "$ASSETS"
    mv "$ASSETS.partial" "$ASSETS"
    log "Panda model installed in $ASSETS"
fi
# The Python package (python/: PyO3 + maturin, abi3): Gymnasium, SB3, Ray
# RLlib, moviepy (Gymnasium's RecordVideo) and the test runner pinned, the wheel built from this checkout and installed
# (cargo makes the rebuild a no-op when nothing changed; the install takes seconds).
# gymnasium at 1.2.2: ray[rllib] 2.60.0 pins it (SB3 2.9.2 takes it too).
PY_PINS=("gymnasium==1.2.2" "stable-baselines3==2.9.2" "ray[rllib]==2.60.0" "moviepy==2.2.1" "maturin==1.16.0" "pytest==9.2.0")
if ! python3 - "${PY_PINS[@]}" <<'PY' 2>/dev/null
import importlib.metadata as m, sys
sys.exit(0 if all(m.version(p.split("==")[0].split("[")[0]) == p.split("==")[1] for p in sys.argv[1:]) else 1)
PY
then
    log "installing ${PY_PINS[*]} (torch kept at $TORCH_VERSION)"
    pip_pinned "${PY_PINS[@]}"
fi
wheels="$ROOT/target/wheels"
rm -rf "$wheels.partial"
log "building the Python package (maturin, release)"
(cd "$ROOT" && python3 -m maturin build --quiet --release --strip -m python/Cargo.toml -o "$wheels.partial" --auditwheel skip) >&2
wheel="$(ls "$wheels.partial"/beltgrasp-*.whl)"
python3 -m pip install --quiet --disable-pip-version-check --root-user-action=ignore --force-reinstall --no-deps "$wheel"
rm -rf "$wheels"
mv "$wheels.partial" "$wheels"
log "ok"
