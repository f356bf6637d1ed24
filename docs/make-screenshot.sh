#!/usr/bin/env bash
# Regenerates docs/viewer.png: the full-size hydrostatic scenario (4000 grains, ~40 s on two
# cores), replayed into a Rerun recording, rendered headless by ../shared/tools/rerun-screenshot
# (Xvfb + Mesa's software Vulkan, viewer rerun-sdk 0.36.3) in the layout the blueprint opens on.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo run --release -- run scenarios/hydrostatic-uncemented.toml --out out/hydrostatic-full --threads 2 --quiet
cargo run --release -- view out/hydrostatic-full/trajectory.mcap --save out/hydrostatic-full/hydrostatic.rrd
../shared/tools/rerun-screenshot out/hydrostatic-full/hydrostatic.rrd docs/viewer.png --size 1600x900 --wait 90
cp out/hydrostatic-full/porosity_vs_pressure.png docs/porosity_vs_pressure.png
