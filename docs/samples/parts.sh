#!/usr/bin/env bash
# Excerpts of the sample outputs that the pages show in part (docs/samples/parts/*.txt),
# cut by the text they start at, so they follow the samples when an output changes.
# Run by regenerate.sh; also on its own: bash docs/samples/parts.sh
set -euo pipefail
samples="$(cd "$(dirname "$0")" && pwd)"
mkdir -p "$samples/parts"

from() {  # from NEW SAMPLE TEXT: SAMPLE.txt from the first line containing TEXT to the end
    local start
    start=$(grep -n -F -m1 -- "$3" "$samples/$2.txt" | cut -d: -f1)
    [ -n "$start" ] || { echo "parts.sh: '$3' not in $2.txt" >&2; exit 1; }
    tail -n "+$start" "$samples/$2.txt" > "$samples/parts/$1.txt"
}
between() {  # between NEW SAMPLE FIRST LAST [N]: from the N-th line with FIRST (default 1)
    # to the next line with LAST
    local start end
    start=$(grep -n -F -- "$3" "$samples/$2.txt" | sed -n "${5:-1}p" | cut -d: -f1)
    [ -n "$start" ] || { echo "parts.sh: '$3' not in $2.txt" >&2; exit 1; }
    end=$(grep -n -F -- "$4" "$samples/$2.txt" | cut -d: -f1 | awk -v s="$start" '$1 >= s' | head -1)
    [ -n "$end" ] || { echo "parts.sh: '$4' not after '$3' in $2.txt" >&2; exit 1; }
    sed -n "${start},${end}p" "$samples/$2.txt" > "$samples/parts/$1.txt"
}
row() {  # row NEW SAMPLE TEXT: the table row with TEXT, with its wrapped continuation lines
    awk -v text="$3" 'found && /^ / { print; next } found { exit }
                      index($0, text) { found = 1; print }' "$samples/$2.txt" \
        > "$samples/parts/$1.txt"
    [ -s "$samples/parts/$1.txt" ] || { echo "parts.sh: '$3' not in $2.txt" >&2; exit 1; }
}

from verify_robust_box verify_robust "robust verification over the box"
between verify_digital_part verify_digital "digital  2000 Hz" "digital NOT VERIFIED" 2
row verify_env_row verify_env "coupled with environment stable"
from tutorial_verify_box_part tutorial_verify_box "robust verification over the box"
from tutorial_robust_part tutorial_robust "robust verification over the box"
between readiness_small_box_part readiness_small_box "readiness:" "grade thresholds"
between readiness_wide_box_part readiness_wide_box "readiness:" "grade thresholds"
