#!/usr/bin/env bash
# MAVProxy as a ground station on the vehicle's MAVLink endpoint (README, MAVLink): starts
# `airside serve --on-ground --mavlink udpin:127.0.0.1:PORT` in a fresh auth directory, runs
# MAVProxy (pip install MAVProxy; not installed by setup.sh) against it with the signing
# passphrase, types `status` after a few seconds and prints what MAVProxy printed, the
# passphrase blanked out. Everything on loopback; both stop by themselves.
# Usage: scripts/mavproxy-status.sh [AIRSIDE_BINARY] (default: target/release/airside).
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${1:-${CARGO_TARGET_DIR:-target}/release/airside}
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
port=${MAVLINK_PORT:-$(python3 -c 'import socket; s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')}
"$bin" serve --listen 127.0.0.1:0 --auth-dir "$dir/auth" --on-ground --duration 25 \
    --mavlink "udpin:127.0.0.1:$port" >"$dir/serve.log" 2>&1 &
serve=$!
for _ in $(seq 100); do [ -s "$dir/auth/mavlink.passphrase" ] && break; sleep 0.1; done
pass=$(cat "$dir/auth/mavlink.passphrase")
(sleep 3; echo "signing key $pass"; sleep 8; echo status; sleep 1; echo exit) |
    timeout 30 mavproxy.py --master "udpout:127.0.0.1:$port" --source-system 255 \
        --state-basedir "$dir" --dialect common 2>&1 |
    sed "s/$pass/PASSPHRASE/g" | grep -v '^Unloading module' || true
kill -INT "$serve" 2>/dev/null || true
wait "$serve" 2>/dev/null || true
grep "^mavlink:" "$dir/serve.log" || tail -n 3 "$dir/serve.log"
