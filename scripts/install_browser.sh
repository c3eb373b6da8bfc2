#!/usr/bin/env bash
# Install Debian's chromium for the browser tests (tests/test_browser.py) if it is missing.
# Idempotent: does nothing when /usr/bin/chromium exists. Needs root or sudo, and apt-get.
# The Python side (playwright) comes from the test extra: pip install -e '.[test]'.
# Do not run `playwright install`: the tests drive this system chromium instead.
set -euo pipefail

if [ -x /usr/bin/chromium ]; then
    echo "chromium is installed: $(/usr/bin/chromium --version 2>/dev/null || echo /usr/bin/chromium)"
    exit 0
fi
if ! command -v apt-get >/dev/null 2>&1; then
    echo "error: apt-get not found; install Chromium so that /usr/bin/chromium exists" >&2
    exit 1
fi
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
    SUDO="sudo"
fi
# Recommended packages are kept: fonts-liberation (text in the scene labels) and
# libgl1-mesa-dri come with them.
$SUDO env DEBIAN_FRONTEND=noninteractive apt-get update -q
$SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium
/usr/bin/chromium --version
