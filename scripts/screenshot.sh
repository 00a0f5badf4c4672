#!/usr/bin/env bash
# make screenshots: the default blueprint as a user sees it — the thesis path mission recorded,
# opened in rerun-sdk's native viewer under Xvfb (software Vulkan) with `--screenshot-to` — and a
# check that the vehicle's hull is in the 3D view (scripts/check_screenshot.py).
# Writes docs/screenshots/viewer.png (or $1). Installs xvfb and mesa-vulkan-drivers if missing.
# Then the web viewer: the same mission served by `tether run --rerun web`, opened in headless
# Chromium by tests/peers/web_screenshot.py (the same pixel checks), into
# docs/screenshots/web-viewer.png (or $2).
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-docs/screenshots/viewer.png}
web_out=${2:-docs/screenshots/web-viewer.png}
scripts/setup.sh
if ! command -v Xvfb >/dev/null || ! ls /usr/share/vulkan/icd.d/lvp_icd*.json >/dev/null 2>&1; then
  apt-get install -y -q xvfb mesa-vulkan-drivers >/dev/null
fi
rerun_bin=$(ls .venv/lib/*/site-packages/rerun_sdk/rerun_cli/rerun | head -1)
tmp=$(mktemp -d)
xpid=""
tpid=""
cleanup() {
  [ -n "$xpid" ] && kill "$xpid" 2>/dev/null
  [ -n "$tpid" ] && kill "$tpid" 2>/dev/null
  rm -rf "$tmp"
}
trap cleanup EXIT
cargo run --release --quiet --bin tether -- run missions/thesis-path-linear-current.toml \
  --rrd "$tmp/path.rrd" >/dev/null
display=:57
Xvfb "$display" -screen 0 1600x900x24 >"$tmp/xvfb.log" 2>&1 &
xpid=$!
sleep 1
# The viewer exits with 102 after writing the screenshot; the PNG is what counts.
DISPLAY=$display timeout 120 "$rerun_bin" --bind 127.0.0.1 --window-size 1600x900 \
  --screenshot-to "$tmp/shot.png" "$tmp/path.rrd" >"$tmp/viewer.log" 2>&1 || true
[ -s "$tmp/shot.png" ] || { echo "no screenshot; viewer log:"; tail -20 "$tmp/viewer.log"; exit 1; }
.venv/bin/python scripts/check_screenshot.py "$tmp/shot.png" "$out"

# The web viewer, served by tether itself on a free port pair.
port=$(.venv/bin/python -c 'import socket
for _ in range(50):
    s = socket.socket(); s.bind(("127.0.0.1", 0)); p = s.getsockname()[1]; t = socket.socket()
    try:
        t.bind(("127.0.0.1", p + 1)); print(p); break
    except OSError:
        pass')
cargo build --release --quiet --bin tether
target/release/tether run missions/thesis-path-linear-current.toml --rerun "web:$port" \
  >"$tmp/web-run.out" 2>&1 &
tpid=$!
for _ in $(seq 1 100); do
  (exec 3<>"/dev/tcp/127.0.0.1/$port") 2>/dev/null && break
  sleep 0.1
done
.venv/bin/python tests/peers/web_screenshot.py \
  "http://127.0.0.1:$port/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A$((port + 1))%2Fproxy" "$web_out" --settle 8
kill -INT "$tpid"
wait "$tpid" || true
tpid=""
echo "wrote $web_out"
