#!/usr/bin/env bash
# setup.sh: the system packages the build and the tests use, installed once on a fresh Debian 12
# (as root, or with sudo). Everything else comes from crates.io through Cargo.
#
#   nasm      OpenH264's x86 assembly (the openh264 crate builds it when nasm is on the PATH): the
#             camera's H.264 encoding is about twice as fast with it (README, Performance). Without
#             it the build still works, with the C fallback.
#   chromium  the browser the console's tests drive headless over the DevTools protocol
#             (tests/tests/console.rs): the page, its WebRTC video, pen input.
#   fonts-dejavu-core  the font of the study's figures (avatar study; resvg renders their labels
#             with the system's fonts, and refuses to make a figure without one).
#   rt-tests  cyclictest, beside which `avatar jitter` measures the 1 kHz loop.
#   stress-ng the load of `avatar jitter --load`.
#   python3-venv  the venv into which tests/tests/fci.rs installs franky-control (the real
#             libfranka) from PyPI, to drive the simulator's FCI endpoint with it.
set -euo pipefail
packages=(nasm chromium fonts-dejavu-core rt-tests stress-ng python3-venv)
# Each package is there when this command or file is.
present() {
  case "$1" in
    fonts-dejavu-core) [ -f /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf ] ;;
    rt-tests) command -v cyclictest >/dev/null 2>&1 ;;
    python3-venv) /usr/bin/python3 -c 'import ensurepip, venv' >/dev/null 2>&1 ;;
    *) command -v "$1" >/dev/null 2>&1 ;;
  esac
}
missing=()
for p in "${packages[@]}"; do
  present "$p" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: ${packages[*]} already installed"
  exit 0
fi
sudo=""
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1; then sudo="sudo"; else
    echo "setup: not root and no sudo: install ${missing[*]} (apt-get install ${missing[*]}) and run again" >&2
    exit 1
  fi
fi
if ! command -v apt-get >/dev/null 2>&1; then
  echo "setup: no apt-get here: install ${missing[*]} with this system's package manager" >&2
  exit 1
fi
echo "setup: installing ${missing[*]}"
$sudo apt-get update -qq
DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${missing[@]}" >/dev/null
echo "setup: installed ${missing[*]}"
