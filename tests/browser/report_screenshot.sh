#!/usr/bin/env bash
# Open a campaign's HTML report in headless Chromium, take a screenshot and check that
# the page parsed, made no console error or network request, and is not blank; and that
# the file stays within the size bound (2 MB; REPORT_MAX_BYTES overrides) and shows no
# NaN and no word axis as "0 values".
#
#   tests/browser/report_screenshot.sh DIR [SCREENSHOT.png]
#
# DIR is a folder written by `dfsim run`; DIR/report.html is written first by `dfsim
# report` when missing (DFSIM names the binary, default: dfsim on PATH). Needs Debian's
# chromium and python3 (standard library only).
set -euo pipefail

dir=${1:?usage: report_screenshot.sh DIR [SCREENSHOT.png]}
shot=${2:-$dir/report-screenshot.png}
report=$dir/report.html
if [[ ! -f $report ]]; then
  "${DFSIM:-dfsim}" report "$dir"
fi
bytes=$(stat -c %s "$report")
max_bytes=${REPORT_MAX_BYTES:-2000000}
if (( bytes > max_bytes )); then
  echo "report_screenshot: $report is $bytes bytes, above the bound of $max_bytes" >&2
  exit 1
fi
if grep -n -o -E '.{0,60}(NaN|: 0 values).{0,20}' "$report" >&2; then
  echo "report_screenshot: the report shows a NaN or an axis without values (above)" >&2
  exit 1
fi
browser=$(command -v chromium || command -v chromium-browser || true)
[[ -n $browser ]] || { echo "report_screenshot: chromium not found (apt-get install chromium)" >&2; exit 2; }

profile=$(mktemp -d)
log=$(mktemp)
trap 'rm -rf "$profile" "$log"' EXIT
flags=(--headless --no-sandbox --disable-gpu --disable-background-networking
  --disable-component-update --disable-sync --no-first-run --user-data-dir="$profile"
  --enable-logging=stderr --v=0)
url="file://$(realpath "$report")"

# The DOM as Chromium parsed it: the three figures must be there.
dom=$(timeout 120 "$browser" "${flags[@]}" --dump-dom "$url" 2>"$log")
svgs=$(grep -o '<svg' <<<"$dom" | wc -l)
if (( svgs < 3 )); then
  echo "report_screenshot: the parsed page holds $svgs figures, expected 3" >&2
  exit 1
fi
timeout 120 "$browser" "${flags[@]}" --screenshot="$shot" --window-size=1280,3200 "$url" 2>>"$log" >/dev/null
if grep -E 'CONSOLE|Uncaught|Failed to load resource|net::ERR' "$log" >&2; then
  echo "report_screenshot: the page logged errors (above)" >&2
  exit 1
fi

python3 - "$shot" <<'PY'
"""Decode the PNG with the standard library and count non-white pixels."""
import struct, sys, zlib

data = open(sys.argv[1], "rb").read()
assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
pos, idat, hdr = 8, b"", None
while pos < len(data):
    n, kind = struct.unpack(">I4s", data[pos:pos + 8])
    body = data[pos + 8:pos + 8 + n]
    if kind == b"IHDR":
        hdr = struct.unpack(">IIBBBBB", body)
    elif kind == b"IDAT":
        idat += body
    pos += 12 + n
w, h, depth, colour, _, _, interlace = hdr
assert depth == 8 and colour in (2, 6) and interlace == 0, f"unexpected PNG format {hdr}"
bpp = 3 if colour == 2 else 4
raw, stride = zlib.decompress(idat), w * bpp
prev, ink, i = bytearray(stride), 0, 0
for _ in range(h):
    f, line = raw[i], bytearray(raw[i + 1:i + 1 + stride])
    i += 1 + stride
    for x in range(stride):
        a = line[x - bpp] if x >= bpp else 0
        b, c = prev[x], prev[x - bpp] if x >= bpp else 0
        if f == 1:
            line[x] = (line[x] + a) & 255
        elif f == 2:
            line[x] = (line[x] + b) & 255
        elif f == 3:
            line[x] = (line[x] + (a + b) // 2) & 255
        elif f == 4:
            p = a + b - c
            pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
            line[x] = (line[x] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
    ink += sum(1 for x in range(0, stride, bpp) if min(line[x:x + 3]) < 200)
    prev = line
share = ink / (w * h)
print(f"report_screenshot: {w}x{h}, {share:.1%} of the pixels inked")
sys.exit(0 if share > 0.02 else "report_screenshot: the screenshot is blank")
PY
echo "report_screenshot: ok ($shot, report $bytes bytes)"
