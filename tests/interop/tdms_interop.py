#!/usr/bin/env python3
"""Interop of wip's TDMS reader with npTDMS, the Python TDMS library (writer and reader).

For each committed test log (testdata/rock1k.csv, testdata/lc50k.csv):
1. npTDMS writes it as TDMS in several contiguous segments, float64 channels with waveform
   properties (wf_start_time, wf_increment, wf_samples) and unit_string; wip reads it to exactly
   the CSV's samples, and `wip analyze` gives exactly the CSV twin's strike table.
2. npTDMS writes it with the hammer pressure as a scaled int16 channel (NI linear scaling
   properties, raw = round((x - b) / a)); wip applies slope * raw + intercept exactly as npTDMS
   does, and its strike table equals that of a CSV made of the same scaled values.
3. npTDMS cannot write interleaved data or incremental metadata, so this script writes such
   segments itself (a new object list, then interleaved segments with no metadata and with
   metadata that only repeats one object, several chunks per segment), checks that npTDMS
   reads them to the CSV's samples, and that wip does too (channels named PV, PH, LC in a group,
   mapped with --vent PV --hammer PH --load LC).

Usage: tdms_interop.py [PATH_TO_WIP_BINARY] (default target/debug/wip).
Prints `tdms: N passed, N failed` and exits 1 on a failure.
"""
import json
import math
import struct
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from nptdms import ChannelObject, GroupObject, RootObject, TdmsFile, TdmsWriter
import harness
from harness import WIP, run, wip

ROOT = Path(__file__).resolve().parents[2]
TMP = Path(tempfile.mkdtemp(prefix="wip-tdms-interop-"))
LOGS = ["rock1k", "lc50k"]
START = np.datetime64("2026-12-15T10:00:00.000000", "us")
# The int16 channel's scale: x = A * raw + B.
A, B = 0.004, 60.0




def read_csv(path):
    """Channel metadata, header, and the columns as float64 arrays (NaN for empty cells)."""
    meta, header, rows = harness.read_csv(path)
    return meta, header, np.array(rows, dtype=np.float64).T


def write_csv(path, header, cols, units):
    with open(path, "w") as f:
        for name, unit in zip(header[1:], units):
            f.write(f"# wip.channel: {name}; unit={unit}; sensor=; topic=/wip/{name}\n")
        f.write(",".join(header) + "\n")
        for row in cols.T:
            f.write(",".join("" if math.isnan(x) else repr(float(x)) for x in row) + "\n")


def data_rows(path):
    """The rows of a CSV file (without comments and the header) as floats, NaN as None."""
    rows = [l for l in Path(path).read_text().splitlines() if not l.startswith("#")][1:]
    return [tuple(float(c) if c else None for c in l.split(",")) for l in rows]


def waveform(period_s, unit, samples):
    return {
        "wf_start_time": START,
        "wf_start_offset": 0.0,
        "wf_increment": period_s,
        "wf_samples": samples,
        "unit_string": unit,
    }


def scale_props():
    return {
        "NI_Scaling_Status": "unscaled",
        "NI_Number_Of_Scales": 1,
        "NI_Scale[0]_Scale_Type": "Linear",
        "NI_Scale[0]_Linear_Slope": A,
        "NI_Scale[0]_Linear_Y_Intercept": B,
        "NI_Scale[0]_Linear_Input_Source": np.uint32(0xFFFFFFFF),
    }


def nptdms_write(out, header, cols, units, period_s, seg_len, int16=None):
    """Contiguous segments written by npTDMS; `int16` names a channel stored as scaled int16.
    Returns the values a reader must produce per channel."""
    n = cols.shape[1]
    expect = {}
    data = {}
    for k, name in enumerate(header[1:]):
        x = cols[k + 1]
        if name == int16:
            raw = np.round((x - B) / A).astype(np.int16)
            data[name] = raw
            expect[name] = raw.astype(np.float64) * A + B
        else:
            data[name] = x
            expect[name] = x
    with TdmsWriter(str(out)) as w:
        for s, start in enumerate(range(0, n, seg_len)):
            objs = [RootObject({"name": out.stem, "author": "tdms_interop.py"}), GroupObject("Rig")] if s == 0 else []
            for k, name in enumerate(header[1:]):
                props = {}
                if s == 0:
                    props = waveform(period_s, units[k], seg_len)
                    if name == int16:
                        props.update(scale_props())
                objs.append(ChannelObject("Rig", name, data[name][start:start + seg_len], properties=props))
            w.write_segment(objs)
    return expect


# --- a hand-written segment writer for what npTDMS does not write ---------------------------

def tdms_string(s):
    b = s.encode()
    return struct.pack("<I", len(b)) + b


def tdms_prop(name, value):
    if isinstance(value, str):
        return tdms_string(name) + struct.pack("<I", 0x20) + tdms_string(value)
    if isinstance(value, float):
        return tdms_string(name) + struct.pack("<Id", 10, value)
    if isinstance(value, int):
        return tdms_string(name) + struct.pack("<Ii", 3, value)
    if isinstance(value, np.datetime64):
        us = int((value - np.datetime64("1904-01-01T00:00:00", "us")) / np.timedelta64(1, "us"))
        sec, frac_us = divmod(us, 1_000_000)
        frac = (frac_us << 64) // 1_000_000
        return tdms_string(name) + struct.pack("<IQq", 0x44, frac, sec)
    raise TypeError(value)


def tdms_meta(objects):
    """objects: (path, index, props) with index None (no data), 'same', or values per chunk."""
    out = struct.pack("<I", len(objects))
    for path, index, props in objects:
        out += tdms_string(path)
        if index is None:
            out += struct.pack("<I", 0xFFFFFFFF)
        elif index == "same":
            out += struct.pack("<I", 0)
        else:
            out += struct.pack("<IIIQ", 20, 10, 1, index)
        out += struct.pack("<I", len(props))
        for k, v in props.items():
            out += tdms_prop(k, v)
    return out


def tdms_segment(toc, meta, raw):
    # kTocMetaData 1<<1, kTocNewObjList 1<<2, kTocRawData 1<<3, kTocInterleavedData 1<<5
    lead = b"TDSm" + struct.pack("<IIQQ", toc, 4713, len(meta) + len(raw), len(meta))
    return lead + meta + raw


def hand_write_interleaved(out, names, cols, units, period_s):
    """A contiguous first segment (new object list, two chunks), interleaved segments without
    metadata (three chunks each), and interleaved segments whose metadata repeats one channel
    with a property (incremental, kTocNewObjList unset)."""
    n = cols.shape[1]
    paths = [f"/'Rig'/'{c}'" for c in names]
    data = [cols[k + 1] for k in range(len(names))]
    chunk = 1000
    segs = []
    first = 2 * chunk
    meta = tdms_meta([("/", None, {"name": out.stem}), ("/'Rig'", None, {})]
                     + [(p, chunk, waveform(period_s, u, chunk)) for p, u in zip(paths, units)])
    raw = b"".join(d[i:i + chunk].astype("<f8").tobytes() for i in (0, chunk) for d in data)
    segs.append(tdms_segment(0b1110, meta, raw))
    pos, k = first, 0
    while pos < n:
        m = min(3 * chunk, n - pos)
        nchunks, rest = divmod(m, chunk)
        if rest:  # the last piece: one chunk of its own size, with new metadata
            nchunks, rest, size = 1, 0, m
        else:
            size = chunk
        block = np.stack([d[pos:pos + m] for d in data], axis=1).astype("<f8")
        raw = block.tobytes()
        if size != chunk:
            meta = tdms_meta([(p, size, {}) for p in paths])
            segs.append(tdms_segment(0b101010, meta, raw))  # metadata, raw, interleaved
            chunk = size
        elif k % 2 == 0:
            segs.append(tdms_segment(0b101000, b"", raw))  # raw, interleaved, metadata reused
        else:
            meta = tdms_meta([(paths[0], "same", {"segment_note": f"segment {k}"})])
            segs.append(tdms_segment(0b101010, meta, raw))
        pos += m
        k += 1
    Path(out).write_bytes(b"".join(segs))
    return len(segs)


# --- the checks ---------------------------------------------------------------------------

def strikes(path, run_id, *extra):
    out = TMP / f"an-{Path(path).name}-{run_id}"
    wip("analyze", path, "--out", out, "--run-id", run_id, "--quiet", *extra)
    lines = (out / "strikes.csv").read_text().splitlines()
    head = lines[0].split(",")
    fi = head.index("file")
    return [",".join(c for i, c in enumerate(l.split(",")) if i != fi) for l in lines]


def check_npTDMS_reads(path, names, expect):
    f = TdmsFile.read(str(path))
    for name in names:
        got = f["Rig"][name][:]
        assert np.array_equal(got, expect[name], equal_nan=True), f"npTDMS reads {name} differently"


def converted(path):
    out = TMP / (Path(path).stem + "-converted.csv")
    wip("convert", path, out, "--quiet")
    return data_rows(out)


def test_float64(log):
    meta, header, cols = read_csv(ROOT / "testdata" / f"{log}.csv")
    units = [meta[n]["unit"] for n in header[1:]]
    period_s = float(cols[0][1] - cols[0][0])
    out = TMP / f"{log}-f64.tdms"
    expect = nptdms_write(out, header, cols, units, period_s, seg_len=cols.shape[1] // 7 + 1)
    check_npTDMS_reads(out, header[1:], expect)
    assert converted(out) == data_rows(ROOT / "testdata" / f"{log}.csv"), "wip reads the CSV's samples"
    insp = wip("inspect", out).stdout
    assert "7 segments read" in insp, insp
    a, b = strikes(out, "twin"), strikes(ROOT / "testdata" / f"{log}.csv", "twin")
    assert len(a) > 2 and a == b, f"strike tables differ ({len(a)} vs {len(b)} lines)"


def test_int16(log):
    meta, header, cols = read_csv(ROOT / "testdata" / f"{log}.csv")
    units = [meta[n]["unit"] for n in header[1:]]
    period_s = float(cols[0][1] - cols[0][0])
    out = TMP / f"{log}-i16.tdms"
    expect = nptdms_write(out, header, cols, units, period_s, seg_len=cols.shape[1] // 5 + 1, int16="p_hammer_psig")
    check_npTDMS_reads(out, header[1:], expect)
    twin_cols = np.vstack([cols[0]] + [expect[n] for n in header[1:]])
    twin = TMP / f"{log}-i16-twin.csv"
    write_csv(twin, header, twin_cols, units)
    assert converted(out) == data_rows(twin), "wip scales the int16 channel as npTDMS does"
    a, b = strikes(out, "i16"), strikes(twin, "i16")
    assert len(a) > 2 and a == b, f"strike tables differ ({len(a)} vs {len(b)} lines)"


def test_interleaved_incremental(log):
    meta, header, cols = read_csv(ROOT / "testdata" / f"{log}.csv")
    units = [meta[n]["unit"] for n in header[1:]]
    period_s = float(cols[0][1] - cols[0][0])
    names = ["PV", "PH", "LC"]
    out = TMP / f"{log}-interleaved.tdms"
    nseg = hand_write_interleaved(out, names, cols, units, period_s)
    check_npTDMS_reads(out, names, {n: cols[k + 1] for k, n in enumerate(names)})
    insp = wip("inspect", out).stdout
    assert f"{nseg} segments read ({nseg - 1} interleaved" in insp, insp
    a = strikes(out, "il", "--vent", "PV", "--hammer", "PH", "--load", "LC")
    b = strikes(ROOT / "testdata" / f"{log}.csv", "il")
    assert len(a) > 2 and a == b, f"strike tables differ ({len(a)} vs {len(b)} lines)"


def test_start_offsets_that_do_not_overlap():
    # npTDMS writes the rock log with the hammer channel's wf_start_offset at 1e8 s: the channels
    # never overlap, which is an error naming the channel (it made a 1e8 s run of 0 strikes); a
    # load cell 0.5 s late is that channel's dropouts, and the log keeps its strikes.
    meta, header, cols = read_csv(ROOT / "testdata" / "rock1k.csv")
    units = [meta[n]["unit"] for n in header[1:]]
    for lag_s, late in ((1e8, "p_hammer_psig"), (0.5, "f_load_n"), (0.0005, "f_load_n")):
        ok = lag_s < 1
        out = TMP / f"rock-lag{lag_s:g}.tdms"
        with TdmsWriter(str(out)) as w:
            objs = [RootObject({"name": "lag"}), GroupObject("Rig")]
            for k, name in enumerate(header[1:]):
                props = waveform(0.001, units[k], cols.shape[1])
                if name == late:
                    props["wf_start_offset"] = lag_s
                objs.append(ChannelObject("Rig", name, cols[k + 1], properties=props))
            w.write_segment(objs)
        r = subprocess.run([WIP, "analyze", out, "--out", TMP / f"lag-{lag_s:g}", "--quiet"],
                           capture_output=True, text=True)
        if ok:
            assert r.returncode == 0, r.stderr
            s = json.loads((TMP / f"lag-{lag_s:g}" / "summary.json").read_text())["runs"][0]
            assert s["n_total"] == 100, s["n_total"]
            if lag_s < 0.001:
                # Half a period off the grid: read from the nearest sample, with a note (the
                # file was lost: "off the sample grid").
                assert "channel `Rig/f_load_n` starts 0.5 ms off the sample grid of the others (wf_start_offset or wf_start_time): read from the nearest sample, +0.5 ms" in r.stderr, r.stderr
        else:
            assert r.returncode == 1, r.stderr
            want = "channel `Rig/p_hammer_psig`: starts 100000000 s after the start of `Rig/p_vent_psig`, after its first 55119 samples end (wf_start_offset or wf_start_time): the channels do not overlap in time; export them with one start, or fix the offsets (file skipped)"
            assert want in r.stderr, r.stderr


def test_many_channels_are_read_in_linear_time():
    # 160,000 channels of two samples (a 13.6 MB file) took 17 s and 1.4 GB: the object list
    # was searched once per object. The missing-channel message lists 30 names and the count.
    out = TMP / "wide.tdms"
    with TdmsWriter(str(out)) as w:
        w.write_segment([ChannelObject("G", f"c{i}", np.zeros(2), properties={"wf_increment": 0.001})
                         for i in range(160_000)])
    import time
    t0 = time.perf_counter()
    r = subprocess.run([WIP, "inspect", out], capture_output=True, text=True)
    took = time.perf_counter() - t0
    assert took < 10, f"{took:.1f} s"
    assert "G/c29, … 159970 more) (a channel's name goes in `--vent NAME`" in r.stdout + r.stderr, (r.stdout + r.stderr)[:2000]


def test_an_unclosed_middle_segment_stops_the_reading_there():
    # Three npTDMS segments of the rock log, the middle one's next-segment offset then set to
    # "unknown" (all ones), as an interrupted write leaves it: the first segment is analysed and
    # the error names the segment (the later lead-in was read as samples and the file lost).
    meta, header, cols = read_csv(ROOT / "testdata" / "rock1k.csv")
    units = [meta[n]["unit"] for n in header[1:]]
    out = TMP / "unclosed.tdms"
    n = cols.shape[1]
    k = n // 3
    with TdmsWriter(str(out)) as w:
        for s in range(3):
            part = slice(s * k, (s + 1) * k if s < 2 else n)
            objs = []
            for c, name in enumerate(header[1:]):
                props = waveform(0.001, units[c], k) if s == 0 else {}
                objs.append(ChannelObject("Rig", name, cols[c + 1][part], properties=props))
            w.write_segment(objs)
    b = bytearray(out.read_bytes())
    s1 = 28 + struct.unpack("<Q", bytes(b[12:20]))[0]
    assert b[s1:s1 + 4] == b"TDSm"
    b[s1 + 12:s1 + 20] = b"\xff" * 8
    out.write_bytes(bytes(b))
    r = subprocess.run([WIP, "analyze", out, "--out", TMP / "unclosed-out", "--quiet"],
                       capture_output=True, text=True)
    assert r.returncode == 1, r.stderr
    want = f"unclosed.tdms (byte {s1}): segment 1: it is marked unclosed (its length unknown, as an interrupted write leaves it), but another segment starts at byte"
    assert want in r.stderr and f"re-export the file to read past it (the {k} samples before it are analysed)" in r.stderr, r.stderr
    s = json.loads((TMP / "unclosed-out" / "summary.json").read_text())["runs"][0]
    assert s["samples"] == k and s["n_total"] > 25, s


def main():
    tests = [(t, log) for log in LOGS for t in (test_float64, test_int16, test_interleaved_incremental)]
    tests.append(test_an_unclosed_middle_segment_stops_the_reading_there)
    tests.append(test_many_channels_are_read_in_linear_time)
    tests.append(test_start_offsets_that_do_not_overlap)
    return run("tdms", tests)


if __name__ == "__main__":
    sys.exit(main())
