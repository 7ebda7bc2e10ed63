#!/usr/bin/env python3
"""Our result tables open with the defaults of the readers engineers use.

1. `strikes.csv` with Python's `csv`, `polars.read_csv()` and `pandas.read_csv()`, all with
   default arguments: the 20 contract columns in order and the appended `e_p_sd_j`, one row
   per strike, the same numbers.
2. `strikes.parquet` with `polars.read_parquet()`: the same rows, and the provenance (wip
   version, inputs, settings) in the file's key-value metadata under `wip`.
3. `summary.csv` with `pandas.read_csv()` and `summary.json` with `json`: one record per run,
   the provenance at the top of the JSON; `summary.json`'s runs as a table in the one call
   docs/outputs.md gives for pandas and for polars.
4. `strikes.parquet` with `pandas.read_parquet()` (pyarrow); a run without a strike writes an
   empty table that keeps its column types.
5. `wip simulate`'s telemetry and truth CSVs with `polars.read_csv()` and `pandas.read_csv()`
   defaults (the header first, the metadata in the sidecar `NAME.csv.meta`), and wip reads the
   log the same with its metadata before the header.

Run with the newest and with the oldest polars, pandas and pyarrow the project supports
(tests/interop/requirements*.txt; scripts/test runs both).

Usage: tables_interop.py PATH_TO_WIP_BINARY. Prints `tables: N passed, N failed`.
"""
import csv
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

import pandas
import polars
from harness import WIP, run

OUT = Path(tempfile.mkdtemp(prefix="wip-tables-"))
COLUMNS = [
    "run_id", "file", "strike", "t0_s", "t_se_s", "pv_t0_psig", "t_pkh_s", "ph_peak_psig",
    "t_hp_s", "t_close_s", "t_hlc_s", "class", "reason", "y0_m", "l_int_m", "e_p_j",
    "e_lint_j", "e_lmax_j", "e_lc_j", "shoot_iters", "e_p_sd_j",
]


def analyse():
    r = subprocess.run(
        # The paper's method: its campaign has abnormal strikes, whose empty cells are checked.
        [WIP, "analyze", "--manifest", "testdata/campaign.toml", "--out", str(OUT), "--quiet",
         "--method", "paper"],
        capture_output=True, text=True,
    )
    if r.returncode != 0:
        raise SystemExit(f"wip analyze failed: {r.stderr}")


def python_rows():
    with open(OUT / "strikes.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_python_csv():
    rows = python_rows()
    assert list(rows[0].keys()) == COLUMNS, list(rows[0].keys())
    assert len(rows) == 106, len(rows)
    assert {r["run_id"] for r in rows} == {"lc50k", "rock1k"}
    assert all(r["class"] in ("normal", "abnormal") for r in rows)


def test_polars_read_csv_defaults():
    df = polars.read_csv(OUT / "strikes.csv")
    assert df.columns == COLUMNS, df.columns
    assert df.height == 106, df.height
    assert df["e_lint_j"].dtype == polars.Float64
    rows = python_rows()
    for k in (0, 7, 105):
        assert df["e_lint_j"][k] == float(rows[k]["e_lint_j"]), k
        assert df["t0_s"][k] == float(rows[k]["t0_s"]), k


def test_pandas_read_csv_defaults():
    df = pandas.read_csv(OUT / "strikes.csv")
    assert list(df.columns) == COLUMNS, list(df.columns)
    assert len(df) == 106, len(df)
    rows = python_rows()
    # pandas' default C float parser is not correctly rounded (it can be 1 ulp off); the table
    # itself is exact (polars and Python read the same bits).
    for k in (0, 7, 105):
        assert math.isclose(df["e_lmax_j"][k], float(rows[k]["e_lmax_j"]), rel_tol=4e-16), k
    # An abnormal strike has no E_p: an empty cell, NaN for pandas.
    abn = df[df["class"] == "abnormal"]
    assert len(abn) > 0 and all(math.isnan(x) for x in abn["e_p_j"])


def test_parquet_rows_and_provenance():
    df = polars.read_parquet(OUT / "strikes.parquet")
    assert df.columns == COLUMNS, df.columns
    csv_df = polars.read_csv(OUT / "strikes.csv")
    assert df.height == csv_df.height
    assert df["e_lint_j"].to_list() == csv_df["e_lint_j"].to_list()
    if hasattr(polars, "read_parquet_metadata"):
        prov = json.loads(polars.read_parquet_metadata(OUT / "strikes.parquet")["wip"])
    else:  # polars before 1.2: the key-value metadata through pyarrow
        import pyarrow.parquet
        prov = json.loads(pyarrow.parquet.read_metadata(OUT / "strikes.parquet").metadata[b"wip"])
    assert prov["command"] == "analyze" and prov["wip_version"], prov
    assert [r["run_id"] for r in prov["runs"]] == ["lc50k", "rock1k"], prov


def test_summaries():
    s = pandas.read_csv(OUT / "summary.csv")
    assert list(s["run_id"]) == ["lc50k", "rock1k"]
    assert list(s["n_total"]) == [6, 100]
    j = json.loads((OUT / "summary.json").read_text())
    assert list(j.keys()) == ["provenance", "runs"], list(j.keys())
    assert j["provenance"]["settings"]["norm"] == "global"
    assert [r["n_total"] for r in j["runs"]] == [6, 100]


def test_summary_json_as_a_table():
    # The calls docs/outputs.md gives.
    pd_runs = pandas.DataFrame(pandas.read_json(OUT / "summary.json", typ="series")["runs"])
    pl_runs = polars.read_json(OUT / "summary.json").select(polars.col("runs").explode()).unnest("runs")
    for df in (pd_runs, pl_runs):
        assert list(df["run_id"]) == ["lc50k", "rock1k"], list(df["run_id"])
        assert list(df["n_total"]) == [6, 100]
    j = json.loads((OUT / "summary.json").read_text())
    assert pl_runs["sum_all_lint_j"].to_list() == [r["sum_all_lint_j"] for r in j["runs"]]
    assert pd_runs["e_p_j_mean"].tolist() == [r["e_p_j_mean"] for r in j["runs"]]


def test_pandas_read_parquet():
    df = pandas.read_parquet(OUT / "strikes.parquet")
    assert list(df.columns) == COLUMNS, list(df.columns)
    want = polars.read_parquet(OUT / "strikes.parquet")
    assert len(df) == want.height == 106
    assert str(df["e_lint_j"].dtype) == "float64" and str(df["strike"].dtype) == "int64"
    assert df["e_lint_j"].tolist() == want["e_lint_j"].to_list()
    abn = df[df["class"] == "abnormal"]
    assert len(abn) > 0 and abn["e_p_j"].isna().all()


def test_an_empty_table_keeps_its_types():
    # A steady log: the valve never opens, no strike.
    log = OUT / "steady.csv"
    with open(log, "w") as f:
        f.write("t_s,p_vent_psig,p_hammer_psig\n")
        for i in range(20000):
            f.write(f"{i / 1000},{90 + 0.01 * (i % 7)},{0.02 * (i % 5)}\n")
    out = OUT / "steady_out"
    r = subprocess.run([WIP, "analyze", log, "--out", out, "--quiet"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    full = polars.read_parquet(OUT / "strikes.parquet")
    empty = polars.read_parquet(out / "strikes.parquet")
    assert empty.height == 0 and empty.schema == full.schema, (empty.schema, full.schema)
    pd_empty = pandas.read_parquet(out / "strikes.parquet")
    assert len(pd_empty) == 0 and str(pd_empty["e_p_j"].dtype) == "float64", pd_empty.dtypes
    assert list(pandas.read_csv(out / "strikes.csv").columns) == COLUMNS


def test_simulated_csvs_open_with_defaults():
    tele, truth = OUT / "sim" / "tele.csv", OUT / "sim" / "truth.csv"
    r = subprocess.run([WIP, "simulate", "--po", "100", "--strikes", "4", "--rate", "2000",
                        "--out", tele, "--truth", truth], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    for f in (tele, truth):
        assert not f.read_text().startswith("#"), f"{f}: the header comes first"
        assert Path(str(f) + ".meta").read_text().startswith("# wip "), "the metadata beside it"
    pl_t, pd_t = polars.read_csv(tele), pandas.read_csv(tele)
    assert pl_t.columns[:3] == ["t_s", "p_vent_psig", "p_hammer_psig"], pl_t.columns
    assert list(pd_t.columns) == pl_t.columns
    assert pl_t["p_vent_psig"].dtype == polars.Float64 and str(pd_t["p_vent_psig"].dtype) == "float64"
    assert pl_t.height == len(pd_t) > 2000
    pl_h, pd_h = polars.read_csv(truth), pandas.read_csv(truth)
    assert pl_h.height == len(pd_h) == 4 and pl_h["e_strike_j"].dtype == polars.Float64
    # wip reads the same log with its metadata in the file, before the header.
    one = OUT / "sim" / "one_file.csv"
    one.write_text(Path(str(tele) + ".meta").read_text() + tele.read_text())
    rows = []
    for f, d in ((tele, "a"), (one, "b")):
        r = subprocess.run([WIP, "analyze", f, "--run-id", "s", "--out", OUT / "sim" / d, "--quiet"],
                           capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        rows.append([l.split(",", 2)[2] for l in (OUT / "sim" / d / "strikes.csv").read_text().splitlines()])
    assert rows[0] == rows[1] and len(rows[0]) >= 4, rows


def main():
    analyse()
    tests = [
        test_python_csv, test_polars_read_csv_defaults, test_pandas_read_csv_defaults,
        test_parquet_rows_and_provenance, test_summaries, test_summary_json_as_a_table,
        test_pandas_read_parquet, test_an_empty_table_keeps_its_types,
        test_simulated_csvs_open_with_defaults,
    ]
    return run("tables", tests)


if __name__ == "__main__":
    sys.exit(main())
