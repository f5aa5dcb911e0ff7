#!/bin/sh
# Regenerate the bundled synthetic experiment, one run after the other.
# Resumable: rerun it after an interruption and finished work is kept.
# TAPBED names the command line to call (default: tapbed).
set -e
cd "$(dirname "$0")"
TAPBED=${TAPBED:-tapbed}
# nu [Hz]  Gamma [g]  seed    (the two frequencies interleaved, so a partial
# set still spans both; the costly strong taps at 25 Hz come last)
for spec in "50 5 11" "25 4 21" "50 10 12" "25 7 22" "50 3 13" "25 2 23" \
            "50 18 14" "25 12 24" "50 30 15" "25 20 25"; do
    set -- $spec
    run=$(printf "nu%shz_g%04.1f" "$1" "$2")
    resume=""
    [ -f "$run/truth/synth.json" ] && resume="--resume"
    $TAPBED synth --nu-hz "$1" --gamma "$2" --seed "$3" --taps 30 --photos 15 \
        --width-mm 12 --count 180 --margin-mm 2 --px-per-mm 26 --style front \
        --tangential truncated --jitter 0.01 --noise 0.02 --renderer rig \
        --jpeg-quality 90 --phi-err-max 1e-3 --quiet $resume -o "$run"
done
