#!/usr/bin/env python3
"""The JUnit XML of `wip compare` against the JUnit schema, with the `xmlschema` package.

1. A JUnit file given on the command line (the golden check of scripts/test) is valid and has
   no failure, and one testsuite per run of testdata/golden.
2. A copy of testdata/golden with four things moved beyond tolerance (an energy, a count, a
   time, a strike removed): `wip compare` exits 3 and its JUnit file is valid, with exactly
   one <failure> per moved field, in that run's testsuite and that field's test case, its
   message naming the field.
3. The schema is not a formality: it rejects a test case without a name and a count that is
   not a number.

The schema is crates/wip-cli/tests/data/junit.xsd (the Ant/Jenkins JUnit layout).
Usage: junit_check.py PATH_TO_WIP_BINARY [JUNIT_FILE]. Prints `junit: N passed, N failed`.
"""
import json
import shutil
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import xmlschema
from harness import WIP, run

ROOT = Path(__file__).resolve().parents[2]
CLEAN = Path(sys.argv[2]) if len(sys.argv) > 2 else None
SCHEMA = xmlschema.XMLSchema(ROOT / "crates/wip-cli/tests/data/junit.xsd")
GOLDEN = ROOT / "testdata/golden"
TMP = Path(tempfile.mkdtemp(prefix="wip-junit-"))


def failures(path):
    """(suite, test case, failure message) of every <failure>."""
    out = []
    for suite in ET.parse(path).getroot().iter("testsuite"):
        for case in suite.iter("testcase"):
            for f in case.iter("failure"):
                out.append((suite.get("name"), case.get("name"), f.get("message")))
    return out


def check_counts(path):
    """The suites' `tests` and `failures` attributes agree with their test cases."""
    root = ET.parse(path).getroot()
    for suite in root.iter("testsuite"):
        cases = suite.findall("testcase")
        failed = [c for c in cases if c.find("failure") is not None]
        assert int(suite.get("tests")) == len(cases), suite.get("name")
        assert int(suite.get("failures")) == len(failed), suite.get("name")
    assert int(root.get("failures")) == sum(int(s.get("failures")) for s in root.iter("testsuite"))


def golden_runs():
    return [r["run_id"] for r in json.loads((GOLDEN / "summary.json").read_text())["runs"]]


def test_clean_file_is_valid_and_passes():
    if CLEAN is None:
        return
    SCHEMA.validate(CLEAN)
    check_counts(CLEAN)
    assert failures(CLEAN) == [], failures(CLEAN)
    suites = [s.get("name") for s in ET.parse(CLEAN).getroot().iter("testsuite")]
    assert suites == golden_runs(), suites


def test_one_failure_per_field_beyond_tolerance():
    new = TMP / "moved"
    shutil.copytree(GOLDEN, new)
    doc = json.loads((new / "summary.json").read_text())
    runs = {r["run_id"]: r for r in doc["runs"]}
    runs["rock1k"]["e_p_j_mean"] *= 1.03  # energies: 1 % by default
    runs["rock1k"]["n_abn"] += 1  # counts: exact
    runs["lc50k"]["t_hp_s_mean"] += 0.2e-3  # times: 1 % of 13.3 ms
    (new / "summary.json").write_text(json.dumps(doc, indent=2))
    lines = (new / "strikes.csv").read_text().splitlines(keepends=True)
    rock = [i for i, line in enumerate(lines) if line.startswith("rock1k,")]
    del lines[rock[10]]
    (new / "strikes.csv").write_text("".join(lines))
    junit = TMP / "moved.xml"
    r = subprocess.run(
        [WIP, "compare", GOLDEN, new, "--junit", junit, "--quiet"], capture_output=True, text=True
    )
    assert r.returncode == 3, (r.returncode, r.stdout, r.stderr)
    SCHEMA.validate(junit)
    check_counts(junit)
    got = sorted((s, c, m.split(":")[0]) for s, c, m in failures(junit))
    want = sorted(
        [
            ("rock1k", "energies", "e_p_j_mean"),
            ("rock1k", "counts", "n_abn"),
            ("lc50k", "times", "t_hp_s_mean"),
            ("rock1k", "strikes", "strikes lost"),
        ]
    )
    assert got == want, got


def test_schema_rejects_what_it_should():
    bad = [
        '<testsuites><testsuite name="a" tests="1" failures="0" errors="0"><testcase/></testsuite></testsuites>',
        '<testsuites><testsuite name="a" tests="one" failures="0" errors="0"/></testsuites>',
    ]
    for text in bad:
        assert not SCHEMA.is_valid(text), text
    ok = '<testsuites><testsuite name="a" tests="1" failures="1" errors="0"><testcase name="b"><failure message="m"/></testcase></testsuite></testsuites>'
    assert SCHEMA.is_valid(ok)


def main():
    tests = [
        test_clean_file_is_valid_and_passes,
        test_one_failure_per_field_beyond_tolerance,
        test_schema_rejects_what_it_should,
    ]
    code = run("junit", tests)
    shutil.rmtree(TMP, ignore_errors=True)
    return code


if __name__ == "__main__":
    sys.exit(main())
