#!/bin/sh
# Set up .venv with hexpath and its dev, ray and bench extras; install open3d's system libraries when root.
set -eu
VENV=${VENV:-.venv}
PYTHON=${PYTHON:-python3}
SYSLIBS="libgl1 libegl1 libx11-6 libusb-1.0-0"

missing=""
if command -v dpkg-query >/dev/null 2>&1; then
    for pkg in $SYSLIBS; do
        dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing="$missing $pkg"
    done
fi
if ! "$PYTHON" -c "import ensurepip, venv" >/dev/null 2>&1; then
    missing="$missing python3-venv"
fi
if [ -n "$missing" ]; then
    if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null 2>&1; then
        echo "setup: installing system packages:$missing"
        apt-get update -qq
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $missing >/dev/null
    else
        echo "setup: missing system packages:$missing" >&2
        echo "setup: run:  sudo apt-get install -y$missing" >&2
        exit 1
    fi
fi

"$PYTHON" -c 'import sys; sys.exit(sys.version_info < (3, 11))' || {
    echo "setup: hexpath needs Python >= 3.11 (found $("$PYTHON" --version 2>&1))" >&2; exit 1; }

[ -x "$VENV/bin/python" ] || "$PYTHON" -m venv "$VENV"
"$VENV/bin/python" -m pip install -q --upgrade pip
"$VENV/bin/python" -m pip install -q -e ".[dev,ray,bench]"
echo "setup: ready ($VENV)"
