#!/usr/bin/env bash
# Regenerate the committed synthetic logs of testdata/ with `wip simulate`. This is a deliberate
# step (the files are inputs of golden tests): run it, look at `git diff --stat`, commit.
set -euo pipefail
cd "$(dirname "$0")"
WIP=${WIP:-../target/debug/wip}
# 50 kHz load-cell characterisation run (tab:experimental_results_mean 1a look), 6 strikes.
"$WIP" simulate --scenario lc --strikes 6 --seed 11 --channels spec --truth lc50k_truth.csv --out lc50k.csv
"$WIP" convert lc50k.csv lc50k.mcap --quiet
# 1 kHz rock run (tab:rockExperiment_results_mean look, 30 % abnormal strikes), 100 strikes.
"$WIP" simulate --scenario rock --strikes 100 --seed 12 --channels spec --truth rock1k_truth.csv --out rock1k.csv
"$WIP" convert rock1k.csv rock1k.mcap --quiet
ls -l ./*.csv ./*.mcap
