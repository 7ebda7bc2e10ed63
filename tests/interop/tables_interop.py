#!/usr/bin/env python3
"""Our result tables open with the defaults of the readers engineers use.

1. `strikes.csv` with Python's `csv`, `polars.read_csv()` and `pandas.read_csv()`, all with
   default arguments: the 20 contract columns in order and the appended `e_p_sd_j`, one row
   per strike, the same numbers.
2. `strikes.parquet` with `polars.read_parquet()`: the same rows, and the provenance (wip
   version, inputs, settings) in the file's key-value metadata under `wip`.
3. `summary.csv` with `pandas.read_csv()` and `summary.json` with `json`: one record per run,
   the provenance at the top of the JSON.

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
    meta = polars.read_parquet_metadata(OUT / "strikes.parquet")
    prov = json.loads(meta["wip"])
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


def main():
    analyse()
    tests = [
        test_python_csv, test_polars_read_csv_defaults, test_pandas_read_csv_defaults,
        test_parquet_rows_and_provenance, test_summaries,
    ]
    return run("tables", tests)


if __name__ == "__main__":
    sys.exit(main())
