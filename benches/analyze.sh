#!/usr/bin/env bash
# End-to-end benchmark of `wip analyze`: generates a 1-hour 1 kHz CSV (about 3.6 M
# rows, 6200 strikes) and a 10-minute 50 kHz MCAP (30 M samples per channel, load cell) with
# `wip simulate` (not committed; kept in OUT_DIR for reruns), then times `wip analyze` on each,
# on 1 and 2 threads, with its peak RSS (GNU time). Each run's outputs stay in
# OUT_DIR/$RES/<file>.t<threads> (RES=res by default), for comparing two binaries' strike tables
# with benches/compare_strikes.py.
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
printf '%-16s %8s %7s %12s %8s %9s %14s %8s %11s\n' file MB threads samples strikes wall_s samples_per_s MB_per_s peak_RSS_MB
for f in "$c60" "$m10"; do
  for t in 1 2; do
    res="$OUT/$RES/$(basename "$f").t$t"
    rm -rf "$res"
    /usr/bin/time -f '%e %M' -o "$OUT/time.txt" "$WIP" analyze "$f" --out "$res" --threads "$t" --quiet
    read -r wall rss_kb < "$OUT/time.txt"
    python3 - "$f" "$t" "$wall" "$rss_kb" "$res/summary.json" <<'PY'
import json, os, sys
f, t, wall, rss, summ = sys.argv[1:]
r = json.load(open(summ))["runs"][0]
mb = os.path.getsize(f) / 1e6
n = r["samples"]
print("%-16s %8.1f %7s %12d %8d %9.2f %14.3e %8.1f %11.1f" % (os.path.basename(f), mb, t, n, r["n_total"], float(wall), n / float(wall), mb / float(wall), int(rss) / 1024))
PY
  done
done
