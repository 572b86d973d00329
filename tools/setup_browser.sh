#!/usr/bin/env bash
# Install Debian's Chromium and ChromeDriver for the browser test of the report
# (tests/test_report_browser.py), unless they are there already. Needs root
# (or sudo) and the Debian package index; says so, with exit code 1, if not.
set -euo pipefail
if command -v chromium >/dev/null 2>&1 && command -v chromedriver >/dev/null 2>&1; then
    exit 0
fi
if [ "$(id -u)" -eq 0 ]; then
    as_root=()
elif command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then
    as_root=(sudo -n)
else
    echo "setup_browser: chromium and chromium-driver (Debian packages) are needed by the browser test;" \
         "install them as root: apt-get install chromium chromium-driver" >&2
    exit 1
fi
echo "setup_browser: installing Debian's chromium and chromium-driver (about a minute)"
export DEBIAN_FRONTEND=noninteractive
if ! "${as_root[@]}" apt-get install -y -q --no-install-recommends chromium chromium-driver >/tmp/setup_browser.log 2>&1; then
    "${as_root[@]}" apt-get update -q >>/tmp/setup_browser.log 2>&1
    "${as_root[@]}" apt-get install -y -q --no-install-recommends chromium chromium-driver >>/tmp/setup_browser.log 2>&1 || {
        echo "setup_browser: apt-get install chromium chromium-driver failed (log: /tmp/setup_browser.log)" >&2
        tail -20 /tmp/setup_browser.log >&2
        exit 1
    }
fi
echo "setup_browser: $(chromium --version 2>/dev/null || echo chromium), $(chromedriver --version 2>/dev/null | head -1)"
