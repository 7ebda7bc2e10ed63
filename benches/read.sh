#!/usr/bin/env bash
# Reader benchmark: generate long logs with `wip simulate` (not committed), then read
# them end to end with `wip inspect`, which reports throughput and its own peak RSS. Two
# lengths of each kind show that memory does not grow with the file. The 10-minute 50 kHz log is
# also read as CSV and as a TDMS file written by npTDMS (tests/interop/requirements.txt), the
# same samples in three formats.
#   benches/read.sh [OUT_DIR]      (WIP=path/to/wip to choose the binary; default release)
set -euo pipefail
cd "$(dirname "$0")/.."
WIP=${WIP:-target/release/wip}
[[ -x $WIP ]] || cargo build --release -p wip-cli
OUT=${1:-$(mktemp -d)}
mkdir -p "$OUT"
gen() { # name scenario strikes rate ext
  local f="$OUT/$1.$5"
  [[ -s $f ]] || "$WIP" simulate --scenario "$2" --strikes "$3" --rate "$4" --channels spec --seed 5 --truth "$OUT/$1_truth.csv" --out "$f" >/dev/null
  echo "$f"
}
# 1 kHz rock-look CSV: 10 minutes and 1 hour (about 1.8 strikes/s).
c10=$(gen rock_10min rock 1080 1000 csv)
c60=$(gen rock_60min rock 6480 1000 csv)
# 50 kHz load-cell-look MCAP: 100 s and 10 minutes (about 1.6 strikes/s).
m2=$(gen lc_100s lc 160 50000 mcap)
m10=$(gen lc_10min lc 970 50000 mcap)
# The same 10 minutes at 50 kHz as CSV and as TDMS (npTDMS, 100 000-sample segments).
m10csv="$OUT/lc_10min.csv"
[[ -s $m10csv ]] || "$WIP" convert "$m10" "$m10csv" --quiet
m10tdms="$OUT/lc_10min.tdms"
[[ -s $m10tdms ]] || python3 - "$m10csv" "$m10tdms" <<'PY'
import sys
import numpy as np
import polars as pl
from nptdms import ChannelObject, TdmsWriter
df = pl.read_csv(sys.argv[1], comment_prefix="#")
dt = float(df["t_s"][1] - df["t_s"][0])
cols = [c for c in df.columns if c != "t_s"]
with TdmsWriter(sys.argv[2]) as w:
    for a in range(0, df.height, 100_000):
        part = df.slice(a, 100_000)
        w.write_segment([ChannelObject("rig", c, part[c].to_numpy().astype(np.float64),
                                       properties={"wf_increment": dt, "wf_start_offset": 0.0,
                                                   "unit_string": c.rsplit("_", 1)[-1]})
                         for c in cols])
PY
printf '%-22s %10s %12s %10s %14s %10s %12s\n' file MB samples span_s samples_per_s MB_per_s peak_RSS_MB
for f in "$c10" "$c60" "$m2" "$m10" "$m10csv" "$m10tdms"; do
  "$WIP" inspect --json "$f" | python3 -c '
import json, sys
d = json.loads(sys.stdin.read())
print("%-22s %10.1f %12d %10.1f %14.3e %10.1f %12.1f" % (d["file"].split("/")[-1], d["bytes"] / 1e6, d["samples"], d["span_s"], d["samples_per_s"], d["mb_per_s"], (d["peak_rss_bytes"] or 0) / 1e6))'
done
