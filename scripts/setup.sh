#!/usr/bin/env bash
# Installs what a fresh machine lacks for the full test suite, and nothing it already has:
# - Debian packages to build the station's gamepad support (libudev-dev, pkg-config), which the
#   test command turns on (`--features gcs/gamepad`); the station's default build needs neither;
# - Debian packages for the station's GUI test (a real window under Xvfb with Mesa's software
#   Vulkan) and for screenshots;
# - the Python rerun-sdk of the rerun crate's version, whose `rerun rrd verify` and
#   `rerun rrd print` read recordings the way the viewer does;
# - pymavlink, the independent MAVLink implementation the MAVLink end-to-end test drives the
#   vehicle with (tests/mavlink/);
# - Slurm (slurmctld, slurmd, its commands) and munge, for the campaign launcher's test, which
#   starts a private single-node cluster of its own (scripts/slurm-local.sh). On a machine with
#   systemd the packages also enable system services of their own; the test does not use them.
# Safe to run again: each step checks first.
set -euo pipefail
cd "$(dirname "$0")/.."

RERUN_SDK_VERSION=0.36.3
PYMAVLINK_VERSION=2.4.50

need_apt=()
command -v xvfb-run >/dev/null 2>&1 || need_apt+=(xvfb xauth)
[ -e /usr/share/vulkan/icd.d/lvp_icd.x86_64.json ] || ls /usr/share/vulkan/icd.d/lvp_icd*.json >/dev/null 2>&1 || need_apt+=(mesa-vulkan-drivers)
ldconfig -p 2>/dev/null | grep -q libxkbcommon-x11.so || need_apt+=(libxkbcommon-x11-0)
ldconfig -p 2>/dev/null | grep -q libvulkan.so.1 || need_apt+=(libvulkan1)
# The station's gamepad support (gilrs) links libudev and finds it with pkg-config.
command -v pkg-config >/dev/null 2>&1 || need_apt+=(pkg-config)
pkg-config --exists libudev 2>/dev/null || need_apt+=(libudev-dev)
# The campaign launcher's test: a real Slurm instance (scripts/slurm-campaign.sh).
command -v slurmctld >/dev/null 2>&1 || need_apt+=(slurmctld)
command -v slurmd >/dev/null 2>&1 || need_apt+=(slurmd)
command -v sbatch >/dev/null 2>&1 || need_apt+=(slurm-client)
command -v munged >/dev/null 2>&1 || need_apt+=(munge)
if [ ${#need_apt[@]} -gt 0 ]; then
    if [ "$(id -u)" = 0 ]; then SUDO=""; else SUDO="sudo"; fi
    echo "setup: installing ${need_apt[*]}"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${need_apt[@]}" >/dev/null
fi

if ! python3 -c "import rerun, sys; sys.exit(0 if rerun.__version__ == '$RERUN_SDK_VERSION' else 1)" 2>/dev/null; then
    echo "setup: installing the Python rerun-sdk==$RERUN_SDK_VERSION"
    python3 -m pip install -q "rerun-sdk==$RERUN_SDK_VERSION"
fi

if ! python3 -c "import importlib.metadata as m, sys; sys.exit(0 if m.version('pymavlink') == '$PYMAVLINK_VERSION' else 1)" 2>/dev/null; then
    echo "setup: installing pymavlink==$PYMAVLINK_VERSION"
    python3 -m pip install -q "pymavlink==$PYMAVLINK_VERSION"
fi
