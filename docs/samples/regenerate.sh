#!/usr/bin/env bash
# Regenerate the sample outputs shown on the documentation's command pages.
# Run from the repository root with synth installed:  bash docs/samples/regenerate.sh
# Each file holds the command line ("$ ...") followed by what it printed; the result
# files the commands read (headline.json, ...) are written to a temporary directory.
set -uo pipefail
export OPENBLAS_NUM_THREADS=1
samples="$(cd "$(dirname "$0")" && pwd)"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cd "$work"

run() {  # run NAME COMMAND...: the command line and its output into NAME.txt
    # verify runs without its 8 s deadline, so that a loaded machine does not turn a slow
    # part inconclusive; its output is otherwise the same (tests/test_docs.py does the same)
    local name=$1; shift
    local extra=()
    [ "$2" = verify ] && extra=(--time-limit none)
    { echo "\$ $*"; "$@" "${extra[@]}" 2>&1; } > "$samples/$name.txt"
}
show() {  # show NAME FILE FIRST LAST: lines FIRST..LAST of a written file, appended to NAME.txt
    { echo; echo "\$ sed -n $3,$4p $2"; sed -n "$3,$4p" "$2"; } >> "$samples/$1.txt"
}

run optimize synth optimize --psi 0.3 --delay 1ms
synth optimize --psi 0.3 --delay 1ms --out headline.json > /dev/null
run verify synth verify --delay 0.1ms
run verify_result synth verify headline.json
run verify_robust synth verify headline.json --uncertain Jj=±5%
run verify_digital synth verify headline.json --sample-rate 2kHz --wide
run verify_env synth verify --delay 0.1ms --environment stiffness=5000Nm/rad,damping=2,mass=0.5
run optimize_robust synth optimize --psi 0.3 --delay 1ms --uncertain Jj=±5% --out robust.json
run optimize_digital synth optimize --psi 0.3 --sample-rate 2kHz --wide --out digital.json
run sweep synth sweep psi --from 0.1 --to 0.5 --steps 5 --delay 1ms
run sweep_rate_box synth sweep sample-rate --from 1kHz --to 4kHz --steps 4 --psi 0.3 --uncertain Jj=±5% --workers 1
run sweep_uncertainty_digital synth sweep uncertainty --param Jj --from 0% --to 10% --steps 3 --psi 0.3 --sample-rate 2kHz --workers 1
run export synth export headline.json --format c-header --out sea_gains.h
show export sea_gains.h 1 40
run export_yaml synth export headline.json --format yaml --out gains.yaml
show export_yaml gains.yaml 1 30
run export_digital synth export digital.json --format c-header --out sea_digital.h
show export_digital sea_digital.h 40 110
run schedule synth schedule --stiffness 1200:2800 --steps 5 --delay 1ms
run plot synth plot bode --delay 0.1ms --out bode.png
run contact synth contact --delay 0.1ms
run contact_headline synth contact headline.json
run simulate synth simulate headline.json --scenario weight

# The readiness of the acceptance designs (docs/readiness.md; gains of tests/test_readiness.py)
run readiness_small_box synth verify --psi 0.3 --delay 1ms --joint-margin 0.1 --gains K1=53049.788623994726,B1=250.47823300415627,K2=-30725.832466194333,B2=-186.3080395926575 --uncertain Jj=±10% --uncertain Ks=±5%
run readiness_wide_box synth verify --psi 0.3 --delay 1ms --joint-margin 0.1 --gains K1=40165.11210137909,B1=218.42190918225646,K2=-20947.81232997556,B2=-155.0287431538945 --uncertain Jj=±10% --uncertain Ks=±5% --uncertain Jm=±5% --uncertain Bm=±20% --uncertain delay=0.9ms:1.1ms

# The tutorial: an actuator from datasheet to firmware (docs/tutorial.md)
mkdir tutorial && cd tutorial && cp "$samples/my_actuator.toml" .
run tutorial_optimize synth optimize my_actuator.toml --out continuous.json
run tutorial_verify_box synth verify continuous.json --uncertain Jj=0.15:0.3
run tutorial_robust synth optimize my_actuator.toml --uncertain Jj=0.15:0.3 --out robust.json
run tutorial_digital synth optimize my_actuator.toml --sample-rate 4kHz --wide --out firmware.json
run tutorial_export synth export firmware.json --format c-header --out knee_gains.h
show tutorial_export knee_gains.h 40 62
run tutorial_simulate synth simulate firmware.json --scenario weight --step 50us --plot weight.png

# the excerpts the pages show in part
bash "$samples/parts.sh"
