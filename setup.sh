#!/usr/bin/env bash
# Install demo-rl and everything its tests need on a fresh Debian machine (run as root, or with sudo for apt).
set -euo pipefail
cd "$(dirname "$0")"

# Chromium drives the browser tests of the recording page (headless; Playwright never downloads a browser).
if ! command -v chromium >/dev/null 2>&1; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get update -qq
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends chromium
fi

# torch==2.13.0 is pinned: pip takes the CPU wheel (an unpinned torch would pull a multi-GB CUDA build).
python -m pip install -q --disable-pip-version-check -e ".[dev,ray]"
echo "demo-rl installed: $(python -m demo_rl --help >/dev/null && echo ok)"
