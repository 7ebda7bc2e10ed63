#!/usr/bin/env python3
"""Interop of wip's LVM reader with the `lvm_read` package (PyPI `lvm-read`).

For each committed test log (testdata/rock1k.csv, testdata/lc50k.csv) this script writes an LVM
(LabVIEW Measurement) twin itself (the format is text; values printed with repr, so they read
back exactly):
- rock1k: tab separator, decimal point, one X column, two segments;
- lc50k: tab separator, decimal commas, no X column (time from X0 + i * Delta_X), three segments.
`lvm_read` must parse each twin and give the CSV's channel values exactly; `wip convert` of the
twin must give the CSV's samples, and `wip analyze` the CSV twin's strike table, exactly.

Usage: lvm_interop.py [PATH_TO_WIP_BINARY] (default target/debug/wip).
Prints `lvm: N passed, N failed` and exits 1 on a failure.
"""
import math
import sys
import tempfile
from pathlib import Path

import lvm_read
import numpy as np
import harness
from harness import run, wip

ROOT = Path(__file__).resolve().parents[2]
TMP = Path(tempfile.mkdtemp(prefix="wip-lvm-interop-"))




def read_csv(path):
    """Channel metadata, header, and the columns as float64 arrays (NaN for empty cells)."""
    meta, header, rows = harness.read_csv(path)
    return meta, header, np.array(rows, dtype=np.float64).T


def data_rows(path):
    """The rows of a CSV file (without comments and the header) as floats, NaN as None."""
    rows = [l for l in Path(path).read_text().splitlines() if not l.startswith("#")][1:]
    return [tuple(float(c) if c else None for c in l.split(",")) for l in rows]


def write_lvm(out, header, cols, units, segments, x_columns, decimal):
    """An LVM file of `segments` segments; returns the row ranges of the segments."""
    names = header[1:]
    nch = len(names)
    t = cols[0]
    period = float(t[1] - t[0])

    def num(x):
        s = "" if math.isnan(x) else repr(float(x))
        return s.replace(".", decimal)

    lines = [
        "LabVIEW Measurement\t",
        "Writer_Version\t2",
        "Reader_Version\t2",
        "Separator\tTab",
        f"Decimal_Separator\t{decimal}",
        "Multi_Headings\tNo",
        f"X_Columns\t{x_columns}",
        "Time_Pref\tRelative",
        "Operator\tlvm_interop.py",
        "Date\t2026/12/15",
        "Time\t10:00:00.000000",
        "***End_of_Header***\t",
        "\t",
    ]
    n = cols.shape[1]
    bounds = [round(k * n / segments) for k in range(segments + 1)]
    ranges = list(zip(bounds[:-1], bounds[1:]))
    for s, (a, b) in enumerate(ranges):
        if s > 0:
            lines.append("")
        per = lambda v: "\t".join([v] * nch)
        lines += [
            f"Channels\t{nch}" + "\t" * nch,
            f"Samples\t{per(str(b - a))}\t",
            f"Date\t{per('2026/12/15')}\t",
            f"Time\t{per('10:00:00.000000')}\t",
            "Y_Unit_Label\t" + "\t".join(units) + "\t",
            f"X_Dimension\t{per('Time')}\t",
            f"X0\t{per(num(t[a]))}\t",
            f"Delta_X\t{per(num(period))}\t",
            "***End_of_Header***" + "\t" * (nch + 1),
            "X_Value\t" + "\t".join(names) + "\tComment",
        ]
        for i in range(a, b):
            x = num(t[i]) if x_columns == "One" else ""
            row = x + "\t" + "\t".join(num(cols[k + 1][i]) for k in range(nch))
            if i == a:
                row += f"\tsegment {s + 1}"
            lines.append(row)
    Path(out).write_text("\r\n".join(lines) + "\r\n")
    return ranges


def strikes(path, run_id):
    out = TMP / f"an-{Path(path).name}-{run_id}"
    wip("analyze", path, "--out", out, "--run-id", run_id, "--quiet")
    lines = (out / "strikes.csv").read_text().splitlines()
    fi = lines[0].split(",").index("file")
    return [",".join(c for i, c in enumerate(l.split(",")) if i != fi) for l in lines]


def check(log, segments, x_columns, decimal):
    csv = ROOT / "testdata" / f"{log}.csv"
    meta, header, cols = read_csv(csv)
    units = [meta[n]["unit"] for n in header[1:]]
    out = TMP / f"{log}.lvm"
    ranges = write_lvm(out, header, cols, units, segments, x_columns, decimal)
    # lvm_read parses it to the same values.
    lvm = lvm_read.read(str(out), read_from_pickle=False, dump_file=False)
    assert lvm["Segments"] == segments, lvm["Segments"]
    assert lvm["Decimal_Separator"] == decimal
    first = 1 if x_columns == "One" else 0
    for s, (a, b) in enumerate(ranges):
        seg = lvm[s]
        assert seg["Channel names"][first:first + len(header) - 1] == header[1:], seg["Channel names"]
        assert seg["comments"][0] == f"segment {s + 1}"
        data = seg["data"]
        if x_columns == "One":
            assert np.array_equal(data[:, 0], cols[0][a:b]), f"segment {s}: lvm_read's X differ"
        for k in range(len(header) - 1):
            got = data[:, first + k]
            assert np.array_equal(got, cols[k + 1][a:b], equal_nan=True), f"segment {s}: lvm_read's {header[k + 1]} differ"
    # wip reads the CSV's samples and finds the same strikes.
    conv = TMP / f"{log}-lvm.csv"
    wip("convert", out, conv, "--quiet")
    assert data_rows(conv) == data_rows(csv), "wip reads the CSV's samples"
    insp = wip("inspect", out).stdout
    assert f"LVM: {segments} segments read (0 restarting time)" in insp, insp
    a, b = strikes(out, "lvm"), strikes(csv, "lvm")
    assert len(a) > 2 and a == b, f"strike tables differ ({len(a)} vs {len(b)} lines)"


def test_rock1k_one_x_column_two_segments():
    check("rock1k", 2, "One", ".")


def test_lc50k_no_x_column_decimal_commas_three_segments():
    check("lc50k", 3, "No", ",")


def main():
    tests = [test_rock1k_one_x_column_two_segments, test_lc50k_no_x_column_decimal_commas_three_segments]
    return run("lvm", tests)


if __name__ == "__main__":
    sys.exit(main())
