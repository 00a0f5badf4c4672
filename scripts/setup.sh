#!/usr/bin/env bash
# Installs what tether needs on a fresh Debian machine and does nothing when it is all there:
#   - Debian packages: pkg-config and libudev-dev (gilrs), tmux (the terminal-UI test),
#     xvfb and mesa-vulkan-drivers (the viewer screenshot test), chromium and fonts-liberation
#     (the web viewer test, headless), slurm-wlm and munge (the single-node Slurm test),
#     python3-venv if venv is missing;
#   - a local Python venv ./.venv with the test peers of requirements-test.txt
#     (rerun-sdk==0.36.3 with the `rerun` viewer/CLI, eclipse-zenoh, pymavlink, and
#     websocket-client that drives Chromium).
# Needs root (or sudo) only when a Debian package is missing.
set -euo pipefail
cd "$(dirname "$0")/.."

# Two `make` runs at once (e.g. `make pilot` while `make test` runs) must not rebuild the venv
# under each other: serialise on a lock file.
exec 9>.setup.lock
flock 9

command -v cargo >/dev/null || {
  echo "setup: cargo not found; install the Rust toolchain with rustup first" >&2
  exit 1
}

missing=()
for pkg in pkg-config libudev-dev tmux xvfb mesa-vulkan-drivers chromium fonts-liberation \
  slurm-wlm munge gstreamer1.0-tools gstreamer1.0-plugins-good gstreamer1.0-plugins-ugly \
  gstreamer1.0-plugins-bad gstreamer1.0-libav gstreamer1.0-rtsp gir1.2-gst-rtsp-server-1.0 \
  python3-gi ffmpeg; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing+=("$pkg")
done
python3 -c 'import venv, ensurepip' 2>/dev/null || missing+=(python3-venv)
if ((${#missing[@]})); then
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  echo "setup: installing Debian packages: ${missing[*]}"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

if ! cmp -s requirements-test.txt .venv/.requirements 2>/dev/null; then
  echo "setup: creating .venv with the test peers (requirements-test.txt)"
  rm -rf .venv
  # `make` puts .venv/bin first on PATH: forget the python3 just removed from there.
  hash -r
  python3 -m venv .venv
  .venv/bin/pip install -q -r requirements-test.txt
  cp requirements-test.txt .venv/.requirements
fi
# The rerun CLI from the venv: never phone home from CI or tests.
.venv/bin/rerun analytics disable >/dev/null 2>&1 || true
