#!/usr/bin/env bash
# Render a bayesmap report.html to a PNG with headless Chromium.
#
#   scripts/screenshot_report.sh REPORT.html [OUT.png] [HEIGHT]
#
# Needs the Debian package `chromium` (apt-get update && apt-get install -y chromium).
# OUT.png defaults to REPORT's directory/report_screenshot.png; HEIGHT (px) to 4000.
set -euo pipefail

if [[ $# -lt 1 || $# -gt 3 ]]; then
    echo "usage: $0 REPORT.html [OUT.png] [HEIGHT]" >&2
    exit 2
fi
report=$1
if [[ ! -f "$report" ]]; then
    echo "$0: no such file: $report" >&2
    exit 2
fi
report_abs=$(cd "$(dirname "$report")" && pwd)/$(basename "$report")
out=${2:-$(dirname "$report_abs")/report_screenshot.png}
height=${3:-4000}

browser=""
for b in chromium chromium-browser google-chrome; do
    if command -v "$b" >/dev/null 2>&1; then browser=$(command -v "$b"); break; fi
done
if [[ -z "$browser" ]]; then
    echo "$0: chromium not found; install it with: apt-get update && apt-get install -y chromium" >&2
    exit 2
fi

profile=$(mktemp -d)
trap 'rm -rf "$profile"' EXIT
out_abs=$(cd "$(dirname "$out")" && pwd)/$(basename "$out")

"$browser" --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
    --disable-background-networking --disable-component-update --disable-sync \
    --user-data-dir="$profile" --hide-scrollbars --window-size=1280,"$height" \
    --screenshot="$out_abs" "file://$report_abs" >/dev/null 2>&1 || true

if [[ ! -s "$out_abs" ]]; then
    echo "$0: chromium did not write $out_abs" >&2
    exit 1
fi
echo "$out_abs"
