#!/usr/bin/env bash
# Opens a report.html in headless Chromium and checks it loaded: the page's own check
# (every <img> decoded, no script or resource error; the element #report-check) must say ok.
# With a second argument, also writes a screenshot of the page there (1280 px wide).
#
#   scripts/check-report.sh OUT/report.html [report.png]
#
# Environment: OMNISLAM_CHROMIUM  the browser binary (default: chromium on PATH; scripts/setup.sh
# installs Debian's). Exit status 0 when the check passed, 1 when it failed, 2 on bad usage.
set -euo pipefail

if [ $# -lt 1 ] || [ $# -gt 2 ] || [ ! -f "$1" ]; then
    echo "usage: $0 REPORT.html [SCREENSHOT.png]" >&2
    exit 2
fi
browser="${OMNISLAM_CHROMIUM:-$(command -v chromium || command -v chromium-browser || true)}"
if [ -z "$browser" ]; then
    echo "check-report: no chromium (run scripts/setup.sh or set OMNISLAM_CHROMIUM)" >&2
    exit 2
fi
page="$(cd "$(dirname "$1")" && pwd)/$(basename "$1")"
profile="$(mktemp -d)"
trap 'rm -rf "$profile"' EXIT
args=(--headless --no-sandbox --disable-gpu --no-first-run --disable-dev-shm-usage
    "--user-data-dir=$profile" --dump-dom)
if [ $# -eq 2 ]; then
    args+=("--screenshot=$2" --window-size=1280,3400 --hide-scrollbars)
fi
check=$("$browser" "${args[@]}" "file://$page" 2>/dev/null | grep -o '<p id="report-check"[^<]*</p>' || true)
text=$(sed -e 's/<[^>]*>//g' <<<"$check")
case "$check" in
*'data-state="ok"'*)
    echo "check-report: $page: ${text#report-check: }"
    ;;
*)
    [ -n "$text" ] || text="no report-check element (not a report, or the page did not load)"
    echo "check-report: $page: ${text#report-check: }" >&2
    exit 1
    ;;
esac
