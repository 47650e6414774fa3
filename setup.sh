#!/usr/bin/env bash
# Sets up glovebox on a fresh Debian machine: the system libraries open3d needs at import, a virtual
# environment in .venv, and the project with its test tools. Safe to run again; fast when already done.
set -euo pipefail
cd "$(dirname "$0")"

need_apt=()
# open3d needs libusb; pyrealsense2 libusb + libudev; the console's browser test headless chromium + its driver
for pkg in libusb-1.0-0 libudev1 libgomp1 chromium chromium-driver; do
  dpkg -s "$pkg" >/dev/null 2>&1 || need_apt+=("$pkg")
done
if [ ${#need_apt[@]} -gt 0 ]; then
  echo "setup: installing system packages: ${need_apt[*]}"
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need_apt[@]}" >/dev/null
fi

if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv"
  python3 -m venv .venv
fi
# Extras beyond the test tools: GLOVEBOX_EXTRAS=bench (IK peers for `glovebox bench ik`), realsense.
extras="test${GLOVEBOX_EXTRAS:+,$GLOVEBOX_EXTRAS}"
stamp=.venv/.glovebox-installed
# reinstall when pyproject.toml changed or other extras are asked for than last time
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ] || [ "$(cat "$stamp")" != "$extras" ]; then
  echo "setup: installing glovebox[$extras] into .venv (first time: a few minutes)"
  .venv/bin/python -m pip install -q --upgrade pip
  .venv/bin/python -m pip install -q -e ".[$extras]"
  echo "$extras" > "$stamp"
fi
# perception's numba kernels compile into their cache (__pycache__) here, once, not in the first node that starts
# (the first time: under a minute; then a cache load of a few seconds)
echo "setup: perception's compiled kernels"
.venv/bin/python -c "from perception import fit_kernels, cloud_kernels; fit_kernels.warm_up(); cloud_kernels.warm_up()"
echo "setup: ready (.venv/bin/glovebox)"
