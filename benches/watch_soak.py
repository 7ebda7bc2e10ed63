#!/usr/bin/env python3
"""`wip watch -` on a long live stream in bounded memory.

Generates a 1 kHz CSV stream on the fly (the committed rock log, repeated with its clock shifted),
as fast as `wip watch` takes it, and reads the resident memory of the `wip` process (VmRSS) when
the stream passes each hour mark in `--marks`. Prints one line per mark and the rows seen.

Usage: benches/watch_soak.py [WIP_BINARY] [--hours 24] [--marks 1,6,12,24]
"""
import argparse
import subprocess
import sys
import threading
import time
from pathlib import Path

ap = argparse.ArgumentParser()
ap.add_argument("wip", nargs="?", default="target/release/wip")
ap.add_argument("--hours", type=float, default=24.0)
ap.add_argument("--marks", default="1,6,12,24")
a = ap.parse_args()
marks = [float(m) for m in a.marks.split(",")]

text = Path("testdata/rock1k.csv").read_text().splitlines()
head = [l for l in text if l.startswith("#") or l.startswith("t_s")]
rows = [l.split(",", 1) for l in text if l and not l.startswith("#") and not l.startswith("t_s")]
period = 1e-3
span = len(rows) * period  # one repetition, s

p = subprocess.Popen([a.wip, "watch", "-"],
                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                     bufsize=1 << 20)
strikes = 0


def count():
    global strikes
    for _ in p.stdout:
        strikes += 1


t = threading.Thread(target=count, daemon=True)
t.start()


def rss_mb():
    for line in Path(f"/proc/{p.pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


start = time.time()
p.stdin.write(("\n".join(head) + "\n").encode())
k = 0
mark = 0
total = a.hours * 3600
n = 0
while n * period < total:
    off = k * span
    chunk = []
    for tt, rest in rows:
        chunk.append(f"{float(tt) + off:.3f},{rest}\n")
    p.stdin.write("".join(chunk).encode())
    n += len(rows)
    k += 1
    while mark < len(marks) and n * period >= marks[mark] * 3600:
        p.stdin.flush()
        time.sleep(0.5)
        print(f"{marks[mark]:5.1f} h of log: VmRSS {rss_mb():6.1f} MB, {strikes} rows so far, "
              f"{time.time() - start:7.1f} s wall", flush=True)
        mark += 1
p.stdin.close()
p.wait()
t.join(timeout=10)
print(f"done: {n} samples ({n * period / 3600:.2f} h of log), {strikes} rows, exit {p.returncode}, "
      f"{time.time() - start:.1f} s wall")
sys.exit(p.returncode)
