#!/usr/bin/env bash
# The pictures in docs/figures: the paper's Figure 4 experiment (a spectrum cascade of the
# preset rig over LP 1000-3200 rpm in 45 steps at κ = 1.58, nodes 5 and 7 vertical) and one
# plot of every other kind, as SVG and as PNG (rsvg-convert, from Debian's librsvg2-bin).
#
#   bash scripts/figures.sh        (about 10 s of simulation on two cores)
set -euo pipefail
cd "$(dirname "$0")/.."
command -v rsvg-convert >/dev/null || { apt-get update -qq && apt-get install -y -qq librsvg2-bin; }
cargo build --quiet --release --bin rotordiag
rd=./target/release/rotordiag
out=docs/figures
mkdir -p "$out"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# Figure 4: 45 speeds, 2 s transient and 2 s record at each.
$rd cascade --preset dual-rotor-rig --lp-rpm 1000:3200 --steps 45 --speed-ratio 1.58 \
    --channel 5y --channel 7y >"$work/cascade.json"
$rd plot "$work/cascade.json" --plot "$out/figure4-cascade-5y.svg" --plot-kind cascade --plot-channel 5y --plot-scale log
$rd plot "$work/cascade.json" --plot "$out/figure4-heatmap-5y.svg" --plot-kind cascade --plot-channel 5y --plot-style heatmap
$rd plot "$work/cascade.json" --plot "$out/figure4-tracks-5y.svg" --plot-kind tracks --plot-channel 5y
$rd plot "$work/cascade.json" --plot "$out/figure4-tracks-7y.svg" --plot-kind tracks --plot-channel 7y

# The paper's point (lp 2000 rpm, hp 3160 rpm): spectrum, orbit, waveform of node 7.
$rd simulate --preset dual-rotor-rig --speed lp=2000 --speed hp=3160 --channel 7x --channel 7y \
    --waveform >"$work/simulation.json"
$rd plot "$work/simulation.json" --plot "$out/spectrum-7y.svg" --plot-kind spectrum --plot-channel 7y --plot-scale log
$rd plot "$work/simulation.json" --preset dual-rotor-rig --plot "$out/orbit-7.svg" --plot-kind orbit --plot-channel 7y
# A quarter of a second of the record, to see the cycles.
$rd simulate --preset dual-rotor-rig --speed lp=2000 --speed hp=3160 --channel 7y --record 0.25 \
    --plot "$out/waveform-7y.svg" --plot-kind waveform >/dev/null

# A measured signal's diagnosis: the example CSV.
$rd diagnose docs/examples/rig-node7y.csv --preset dual-rotor-rig --plot "$out/diagnosis-rig-node7y.svg" >/dev/null

for svg in "$out"/*.svg; do
    rsvg-convert "$svg" -o "${svg%.svg}.png"
done
# The heatmap's SVG is a rectangle per bin (2 MB); its PNG is what docs/guide.md shows.
rm "$out/figure4-heatmap-5y.svg"
ls -l "$out"
