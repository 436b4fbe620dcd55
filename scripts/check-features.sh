#!/usr/bin/env bash
# One feature set. Every crate that `cargo build -p airside` compiles must be resolved with the
# features it has in a build of the whole workspace, or the two builds share no artifacts and
# `-p airside` after the station rebuilds about a hundred crates; and every crate of the
# station's default build (`cargo run -p gcs`, no gamepad) as in the test build, so the test
# command's fresh-machine step (scripts/test.sh) rebuilds the station alone. Compares
# `cargo tree`'s resolved features (no build, seconds) and names the crates that differ.
set -euo pipefail
cd "$(dirname "$0")/.."
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
tree() { cargo tree --locked --prefix none -f '{p} [{f}]' "$@"; }
tree -p airside -e normal,build > "$tmp/airside"
tree --workspace -e normal,build > "$tmp/workspace"
tree -p gcs -e normal,build > "$tmp/gcs"
tree --workspace -e normal,build,dev --features gcs/gamepad > "$tmp/test"
python3 - "$tmp" <<'PY'
import re, sys
def load(path):
    out = {}
    for line in open(path):
        m = re.match(r'^(\S+ v\S+)(?: \(.*?\))? \[(.*)\]( \(\*\))?$', line.strip())
        if m:
            out.setdefault(m.group(1), set()).update(f for f in m.group(2).split(',') if f)
    return out
d = sys.argv[1]
bad = 0
for small, big, what in [("airside", "workspace", "-p airside and the workspace"),
                         ("gcs", "test", "-p gcs and the test build")]:
    a, w = load(f"{d}/{small}"), load(f"{d}/{big}")
    for p in sorted(a):
        # The station itself differs from its test build by the gamepad feature, on purpose.
        if p in w and w[p] != a[p] and not p.startswith("gcs v"):
            bad += 1
            print(f"check-features: {p} differs between {what}: {', '.join(sorted(w[p] ^ a[p]))}")
    print(f"check-features: {len(a)} crates of -p {small} checked against the {big} build")
if bad:
    print("check-features: name these features in airside/Cargo.toml (see the comment there)")
    sys.exit(1)
PY
