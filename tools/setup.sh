#!/usr/bin/env bash
# Set up vdga from nothing: the Debian library Open3D needs, a .venv in the repo root, the
# package in editable mode. Quick when everything is already in place.
set -euo pipefail
cd "$(dirname "$0")/.."

# grep without -q reads all input: with -q, ldconfig dies of SIGPIPE and pipefail reports failure.
if ! ldconfig -p 2>/dev/null | grep 'libusb-1.0.so.0' >/dev/null; then
  echo "setup: installing libusb-1.0-0 (Open3D needs it)"
  if [ "$(id -u)" = "0" ]; then SUDO=""; else SUDO="sudo"; fi
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq libusb-1.0-0 >/dev/null
fi

if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv"
  python3 -m venv .venv
fi
echo "setup: installing vdga into .venv"
log=.venv/setup-pip.log
if ! .venv/bin/python -m pip install -q --disable-pip-version-check -e '.[dev,cluster]' >"$log" 2>&1; then
  grep -v "is ignored: it is neither a file nor a directory" "$log" | tail -20
  echo "setup: pip install failed (full log: $log)"; exit 1
fi
.venv/bin/python -c "import vdga, open3d, rerun, cv2, rosbags" || { echo "setup: import check failed"; exit 1; }
echo "setup: done"
