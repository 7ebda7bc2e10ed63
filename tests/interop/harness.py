"""What the interop scripts share: the `wip` binary under test and the test runner.

Each script is run as `python3 tests/interop/NAME.py PATH_TO_WIP_BINARY` and prints one
`NAME: N passed, N failed` line; it exits 1 if any test failed.
"""
import math
import subprocess
import sys
import traceback
from pathlib import Path

WIP = sys.argv[1] if len(sys.argv) > 1 else "target/debug/wip"


def wip(*args):
    """Run `wip ARGS`; a non-zero exit is an AssertionError carrying its stderr."""
    r = subprocess.run([WIP, *map(str, args)], capture_output=True, text=True)
    if r.returncode != 0:
        raise AssertionError(f"wip {' '.join(map(str, args))} failed ({r.returncode}): {r.stderr}")
    return r


UNIT_SUFFIXES = [("_psig", "psig"), ("_psia", "psia"), ("_psi", "psi"), ("_kpa", "kPa"),
                 ("_bar", "bar"), ("_pa", "Pa"), ("_lbf", "lbf"), ("_n", "N")]


def read_csv(path):
    """A CSV that wip wrote or reads: channel metadata (`# wip.channel:` lines of its sidecar
    `NAME.csv.meta` or before its header; a channel without one has the unit its name's suffix
    gives, as in wip), header, and the rows as floats (NaN for empty cells)."""
    meta, header, rows = {}, None, []
    side = Path(str(path) + ".meta")
    lines = side.read_text().splitlines() if side.exists() else []
    for line in lines + Path(path).read_text().splitlines():
        if line.startswith("# wip.channel: "):
            name, *kv = line[len("# wip.channel: "):].split(";")
            meta[name.strip()] = dict(p.strip().split("=", 1) for p in kv)
        elif line.startswith("#"):
            continue
        elif header is None:
            header = line.split(",")
        else:
            rows.append([float(c) if c else math.nan for c in line.split(",")])
    for name in header[1:]:
        unit = next((u for s, u in UNIT_SUFFIXES if name.lower().endswith(s)), "")
        meta.setdefault(name, {"unit": unit})
    return meta, header, rows


def run(name, tests):
    """Run `tests` (callables, or (callable, argument) pairs), print each outcome and the
    summary line; return the exit code."""
    passed = failed = 0
    for t in tests:
        fn, arg = t if isinstance(t, tuple) else (t, None)
        label = fn.__name__ if arg is None else f"{fn.__name__}[{arg}]"
        try:
            fn() if arg is None else fn(arg)
            passed += 1
            print(f"ok   {label}")
        except Exception:
            failed += 1
            print(f"FAIL {label}")
            traceback.print_exc()
    print(f"{name}: {passed} passed, {failed} failed")
    return 1 if failed else 0
