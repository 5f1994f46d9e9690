#!/bin/bash
# The README's transfer analysis ("Across the reality gap"): light-circle and heat-light rule
# sets of the strength LCS (lc-*, hl-*) and of the accuracy learner (lcx-*, hlx-*) trained in the nominal world and
# with domain randomisation, each evaluated frozen over
# the default perturbation grid on both bodies (seeds 0-4, not used for training or tuning).
# Run from the repository root: bash docs/results/transfer/run.sh   (about 12 min on 2 cores)
set -euo pipefail
OUT=docs/results/transfer
# The randomisation: every 50 cycles, sensor noise, flipped bits, a cycle of latency,
# dropouts, delays, drive lag, a wheel gain error and the robot's speed, each up to about
# the grid's middle strength. (Up to the grid's strongest, the strength LCS learns no clean
# policy in 3,000 cycles: frozen in the nominal world it scores 0.0-0.56; README.)
RAND=(--set randomize.every=50
      --set randomize.sensors.noise_std=0:0.1 --set randomize.sensors.flip_prob=0:0.02
      --set randomize.sensors.latency=0:1 --set randomize.sensors.dropout_prob=0:0.05
      --set randomize.sensors.delay_steps=0:10 --set randomize.motors.time_constant=0:0.05
      --set randomize.motors.gain_left=0:0.1 --set randomize.robot.speed=0.15:0.25)
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
animat run light-circle --seed 3000 --cycles 3000 --no-record -q --out "$T/lc-nominal"
animat run light-circle --seed 3000 --cycles 3000 --no-record -q --out "$T/lc-random" "${RAND[@]}"
animat run light-circle --seed 3000 --cycles 3000 --no-record -q --out "$T/lcx-nominal" --set lcs.kind=accuracy
animat run light-circle --seed 3000 --cycles 3000 --no-record -q --out "$T/lcx-random" --set lcs.kind=accuracy "${RAND[@]}"
animat run heat-light --seed 3000 --no-record -q --out "$T/hl-nominal"
animat run heat-light --seed 3000 --no-record -q --out "$T/hl-random" "${RAND[@]}"
XCS=(--set lcs.kind=accuracy --set coordinator.kind=accuracy)
animat run heat-light --seed 3000 --no-record -q --out "$T/hlx-nominal" "${XCS[@]}"
animat run heat-light --seed 3000 --no-record -q --out "$T/hlx-random" "${XCS[@]}" "${RAND[@]}"
# Each randomised rule set is compared point by point with its nominal-trained one
# (--against: the points where it scores at least as well).
for k in lc-nominal lc-random lcx-nominal lcx-random; do
  cp "$T/$k/ruleset.json" "$OUT/$k.ruleset.json"
  vs=()
  [[ $k == *-random ]] && vs=(--against "$OUT/${k%-random}-nominal")
  animat transfer "$OUT/$k.ruleset.json" --preset light-circle --seeds 5 --heartbeat 0 --out "$OUT/$k" ${vs[@]+"${vs[@]}"}
done
for k in hl-nominal hl-random hlx-nominal hlx-random; do
  cp "$T/$k/ruleset.json" "$OUT/$k.ruleset.json"
  vs=()
  [[ $k == *-random ]] && vs=(--against "$OUT/${k%-random}-nominal")
  animat transfer "$OUT/$k.ruleset.json" --preset heat-light --cycles 2000 --seeds 5 --heartbeat 0 --out "$OUT/$k" ${vs[@]+"${vs[@]}"}
done
