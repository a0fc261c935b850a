#!/usr/bin/env bash
# Installs the Debian 12 packages stiffscope needs (as root), skipping the ones already present.
set -euo pipefail
pkgs=(build-essential cmake pkg-config libeigen3-dev libceres-dev libopencv-dev libaravis-dev libusb-1.0-0-dev
      aravis-tools chromium chromium-driver libgtest-dev libgmock-dev libbenchmark-dev libcli11-dev nlohmann-json3-dev
      libyaml-cpp-dev libssl-dev libcpp-httplib-dev iproute2 tmux parallel python3)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "installing: ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
