#!/usr/bin/env bash
# Installs what the station's windowed test needs on a fresh Debian machine: a virtual X server
# (xvfb), Mesa's software Vulkan driver (llvmpipe, which wgpu picks when there is no GPU) and
# the X11 keyboard library winit loads. Does nothing when they are already there.
set -euo pipefail
missing=()
command -v xvfb-run >/dev/null 2>&1 || missing+=(xvfb)
dpkg -s mesa-vulkan-drivers >/dev/null 2>&1 || missing+=(mesa-vulkan-drivers)
dpkg -s libxkbcommon-x11-0 >/dev/null 2>&1 || missing+=(libxkbcommon-x11-0)
if ((${#missing[@]})); then
    echo "gui-setup: installing ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends "${missing[@]}" xauth
fi
# winit and Mesa want a private runtime directory.
: "${XDG_RUNTIME_DIR:=/tmp/heliland-xdg-$(id -u)}"
mkdir -p "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR"
echo "gui-setup: ready (XDG_RUNTIME_DIR=$XDG_RUNTIME_DIR)"
