#!/usr/bin/env bash
# End-to-end benchmark of `wip analyze` against a peer measured in the same run.
#
# Generates (with `wip simulate`, not committed; kept in OUT_DIR for reruns) a 1-hour 1 kHz rock
# CSV (about 3.6 M rows, 6400 strikes) and a 10-minute 50 kHz load-cell MCAP (30 M samples per
# channel, protobuf messages, the default). With LONG=1 also the paper's 2-hour rock test at
# 50 kHz (360 M samples per channel), as four 30-minute MCAP files of one run (one file holds at
# most 1e8 samples).
#
# Prints, for each log and for 1 and 2 threads, the best wall time of the whole `wip analyze`
# process over ROUNDS rounds (default 5; 3 for the 2-hour log) with its peak RSS (GNU time),
# samples/s of log, and the speed-up of 2 threads over 1: the ratio of the bests, and the median
# of each round's own ratio (the runs on 1 and 2 threads interleaved, so a round's two runs see
# about the same state of a machine whose speed drifts). Then the peer: polars' bare
# `read_csv` of the same CSV in-process against the whole `wip analyze` process, interleaved
# (5 rounds of one polars read and one `wip` run on each thread count, so both see the same
# state of a shared machine), best of 5 each, and the ratio. Last, the machine's own scaling (two
# independent 1-thread runs at once against one alone). Each run's outputs stay in
# OUT_DIR/$RES/<file>.t<threads> (RES=res by default), for comparing two binaries' strike
# tables with benches/compare_strikes.py.
#   benches/analyze.sh [OUT_DIR]    (WIP=path/to/wip to choose the binary; default release)
set -euo pipefail
cd "$(dirname "$0")/.."
WIP=${WIP:-target/release/wip}
[[ -x $WIP ]] || cargo build --release -p wip-cli
OUT=${1:-/tmp/wip-bench}
RES=${RES:-res}
mkdir -p "$OUT/$RES"
gen() { # name scenario strikes rate ext
  local f="$OUT/$1.$5"
  [[ -s $f ]] || "$WIP" simulate --scenario "$2" --strikes "$3" --rate "$4" --channels spec --seed 5 --truth "$OUT/$1_truth.csv" --out "$f" >/dev/null
  echo "$f"
}
c60=$(gen rock_60min rock 6480 1000 csv)
m10=$(gen lc_10min lc 970 50000 mcap)
runs=("$c60" "$m10")
if [[ ${LONG:-0} == 1 ]]; then
  long=()
  # 3150 cycles of the rock scenario (1.75 strikes/s) are 1804 s: 90 M samples per file.
  for part in 1 2 3 4; do
    long+=("$(gen "rock50k_30min_part$part" rock 3150 50000 mcap)")
  done
  runs+=("${long[*]}")
fi

echo "machine: $(nproc) cores, $(uname -m), $(date -u +%F); wip: $("$WIP" --version)"
printf '%-28s %8s %7s %12s %8s %9s %14s %8s %11s\n' log MB threads samples strikes wall_s samples_per_s MB_per_s peak_RSS_MB
declare -A best_wall best_rss
for files in "${runs[@]}"; do
  read -r -a fs <<< "$files"
  name=$(basename "${fs[0]}")
  [[ ${#fs[@]} -gt 1 ]] && name="$name+$(( ${#fs[@]} - 1 )) more"
  # Rounds of one run on each thread count, so that both see the same state of the machine:
  # ROUNDS (default 5) for the two shorter logs, 3 for the 2-hour one.
  rounds=${ROUNDS:-5}
  [[ $rounds =~ ^[1-9][0-9]*$ ]] || { echo "ROUNDS must be a whole number of at least 1" >&2; exit 2; }
  [[ ${#fs[@]} -gt 1 ]] && rounds=3
  round_ratios=()
  for ((rep = 1; rep <= rounds; rep++)); do
    declare -A this=()
    for t in 1 2; do
      res="$OUT/$RES/$(basename "${fs[0]}").t$t"
      rm -rf "$res"
      /usr/bin/time -f '%e %M' -o "$OUT/time.txt" "$WIP" analyze "${fs[@]}" --run-id bench --out "$res" --threads "$t" --quiet 2>/dev/null
      read -r wall rss_kb < "$OUT/time.txt"
      this[$t]=$wall
      best=${best_wall[$name.$t]:-}
      if [[ -z $best ]] || python3 -c "import sys; sys.exit(not float('$wall') < float('$best'))"; then
        best_wall[$name.$t]=$wall
        best_rss[$name.$t]=$rss_kb
      fi
    done
    round_ratios+=("$(python3 -c "print(float('${this[1]}') / float('${this[2]}'))")")
  done
  for t in 1 2; do
    res="$OUT/$RES/$(basename "${fs[0]}").t$t"
    python3 - "$name" "$t" "${best_wall[$name.$t]}" "${best_rss[$name.$t]}" "$res/summary.json" "${fs[@]}" <<'PY'
import json, os, sys
name, t, wall, rss, summ, *files = sys.argv[1:]
r = json.load(open(summ))["runs"][0]
mb = sum(os.path.getsize(f) for f in files) / 1e6
n = r["samples"]
print("%-28s %8.1f %7s %12d %8d %9.2f %14.3e %8.1f %11.1f" % (name, mb, t, n, r["n_total"], float(wall), n / float(wall), mb / float(wall), int(rss) / 1024))
PY
  done
  python3 -c "import statistics; r = [float(x) for x in '${round_ratios[*]}'.split()]; print('  %s: 2 threads %.2fx faster than 1 (best of %d each); same-round ratios %s, median %.2fx' % ('$name', float('${best_wall[$name.1]}') / float('${best_wall[$name.2]}'), len(r), ' '.join('%.2f' % x for x in r), statistics.median(r)))"
done
# The peer, interleaved with wip on the same CSV.
python3 - "$c60" "$WIP" "$OUT/$RES/peer" <<'PY'
import subprocess, sys, time
import polars as pl
csv, wip, out = sys.argv[1:]
best = {"polars": float("inf"), 1: float("inf"), 2: float("inf")}
for _ in range(5):
    t0 = time.perf_counter()
    pl.read_csv(csv, comment_prefix="#")
    best["polars"] = min(best["polars"], time.perf_counter() - t0)
    for t in (1, 2):
        t0 = time.perf_counter()
        subprocess.run([wip, "analyze", csv, "--run-id", "bench", "--out", out, "--threads", str(t), "--quiet"],
                       stderr=subprocess.DEVNULL, check=True)
        best[t] = min(best[t], time.perf_counter() - t0)
w = min(best[1], best[2])
name = csv.rsplit("/", 1)[-1]
print("polars read_csv of %s: %.3f s (in-process); wip analyze end to end %.3f s (1 thread) / %.3f s (2): "
      "%.2fx polars (best of 5 each, interleaved)" % (name, best["polars"], best[1], best[2], w / best["polars"]))
PY
# The machine's own scaling, for the speed-ups above: one 1-thread run of the MCAP alone against
# two at once (independent processes, nothing shared), interleaved, best of 3 each. Two cores
# that share caches and memory (or are one core's two hyperthreads) do less than twice the work.
python3 - "$m10" "$WIP" "$OUT/$RES/pair" <<'PY'
import subprocess, sys, time
mcap, wip, out = sys.argv[1:]
run = lambda k: subprocess.Popen([wip, "analyze", mcap, "--run-id", "bench", "--out", "%s%d" % (out, k),
                                  "--threads", "1", "--quiet"], stderr=subprocess.DEVNULL)
alone = two = float("inf")
for _ in range(3):
    t0 = time.perf_counter(); run(0).wait(); alone = min(alone, time.perf_counter() - t0)
    t0 = time.perf_counter(); ps = [run(1), run(2)]; [p.wait() for p in ps]; two = min(two, time.perf_counter() - t0)
print("machine: two 1-thread runs of %s at once %.2f s, one alone %.2f s: %.2fx the work on 2 cores "
      "(the ceiling for a 1-to-2-thread speed-up here)" % (mcap.rsplit("/", 1)[-1], two, alone, 2 * alone / two))
PY
