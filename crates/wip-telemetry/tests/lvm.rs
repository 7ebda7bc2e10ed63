//! The LVM reader: decimal commas and two segments, X columns One, Multi and No, segments that
//! continue or restart time, units from the header and the names, and errors with their line.

mod common;

use common::*;
use std::path::PathBuf;
use wip_telemetry::{open, Format, Role, TimeRange};

fn file(name: &str, text: &str) -> (tempfile::TempDir, PathBuf) {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join(name);
    std::fs::write(&p, text).unwrap();
    (d, p)
}

fn header(x_columns: &str, decimal: &str) -> String {
    format!(
        "LabVIEW Measurement\t\nWriter_Version\t2\nReader_Version\t2\nSeparator\tTab\nDecimal_Separator\t{decimal}\nMulti_Headings\tNo\nX_Columns\t{x_columns}\nTime_Pref\tRelative\nOperator\trig\nDate\t2026/12/15\nTime\t10:45:47,0352\n***End_of_Header***\t\n\t\n"
    )
}

fn segment_header(x0: &str, dx: &str, units: [&str; 2]) -> String {
    format!(
        "Channels\t2\t\t\nSamples\t3\t3\t\nDate\t2026/12/15\t2026/12/15\t\nTime\t10:45:47,0352\t10:45:47,0352\t\nY_Unit_Label\t{}\t{}\t\nX_Dimension\tTime\tTime\t\nX0\t{x0}\t{x0}\t\nDelta_X\t{dx}\t{dx}\t\n***End_of_Header***\t\t\t\n",
        units[0], units[1]
    )
}

/// Two segments with decimal commas: the second continues the time of the first.
fn two_segments() -> String {
    let mut s = header("One", ",");
    s += &segment_header("0,0000000000000000E+0", "5,000000E-4", ["psig", "psig"]);
    s += "X_Value\tp_vent_psig\tp_hammer_psig\tComment\n";
    s += "0,000000\t100,5\t0,25\tstart\n0,000500\t101,25\t-0,5\n0,001000\t99,75\t1,0\n\n";
    s += &segment_header("1,5000000000000000E-3", "5,000000E-4", ["psig", "psig"]);
    s += "X_Value\tp_vent_psig\tp_hammer_psig\tComment\n";
    s += "0,001500\t98,5\t\t\n0,002000\t97,0\t2,5\n0,002500\t96,125\t3,0\n";
    s
}

#[test]
fn decimal_commas_and_two_segments() {
    let (_d, p) = file("rig.lvm", &two_segments());
    assert_eq!(Format::sniff(&p).unwrap(), Format::Lvm);
    let r = open_all(&p);
    assert!(r.error.is_none(), "{:?}", r.error);
    assert_eq!(r.header.period_ns, 500_000);
    assert_eq!(r.t0_ns, Some(0));
    assert_eq!(r.values[0], [100.5, 101.25, 99.75, 98.5, 97.0, 96.125]);
    assert!(same(&r.values[1], &[0.25, -0.5, 1.0, f64::NAN, 2.5, 3.0]));
    assert_eq!(r.report.dropouts, 1);
    assert_eq!(r.report.samples, 6);
    assert!(r.report.gaps.is_empty());
    assert_eq!(r.header.channels[1].unit, "psig");
    assert_eq!(r.header.role_index(Role::Hammer, None).unwrap(), 1);
    assert!(r.header.comments.contains(&"lvm Operator: rig".to_string()));
    assert_eq!(
        r.describe,
        ["LVM: 2 segments read (0 restarting time), separator tab, decimal comma, X columns One"]
    );
}

#[test]
fn a_segment_that_restarts_time_follows_the_previous_one() {
    let mut s = header("No", ".");
    for _ in 0..2 {
        s += &segment_header("0.0000000000000000E+0", "0.001000", ["", ""]);
        s += "X_Value\tVent (psig)\tF [N]\tComment\n";
        s += "\t1.5\t10\n\t2.5\t20\n\t3.5\t30\n\n";
    }
    let (_d, p) = file("restart.lvm", &s);
    let r = open_all(&p);
    assert!(r.error.is_none(), "{:?}", r.error);
    assert_eq!(r.header.period_ns, 1_000_000);
    assert_eq!(r.values[0], [1.5, 2.5, 3.5, 1.5, 2.5, 3.5]);
    assert_eq!(r.report.blocks, 1, "one stretch: no gap, no overlap");
    let units: Vec<_> = r.header.channels.iter().map(|c| c.unit.as_str()).collect();
    assert_eq!(units, ["psig", "N"], "units from the names");
    assert!(r.describe[0].contains("2 segments read (1 restarting time)"));
}

#[test]
fn multi_x_columns_must_agree() {
    let mut s = header("Multi", ".");
    s += "Channels\t2\t\t\t\nSamples\t3\t\t3\t\nY_Unit_Label\tpsig\t\tN\t\nX_Dimension\tTime\t\tTime\t\nX0\t0\t\t0\t\nDelta_X\t0.001\t\t0.001\t\n***End_of_Header***\t\t\t\t\n";
    s += "X_Value\tPV\tX_Value\tLC\tComment\n0.000\t1\t0.000\t10\n0.001\t2\t0.001\t20\n0.002\t3\t0.002\t30\n";
    let (_d, p) = file("multi.lvm", &s);
    let r = open_all(&p);
    assert!(r.error.is_none(), "{:?}", r.error);
    assert_eq!(r.values, [vec![1.0, 2.0, 3.0], vec![10.0, 20.0, 30.0]]);
    assert_eq!(r.header.channels[1].unit, "N");
    let bad = s.replace("0.002\t3\t0.002", "0.002\t3\t0.009");
    let (_d, p) = file("multi.lvm", &bad);
    let r = open_all(&p);
    let e = r
        .error
        .unwrap()
        .to_string()
        .replace(&p.display().to_string(), "F");
    assert_eq!(e, "F:24: the X column of channel `LC` (0.009 s) differs from the first X column (0.002 s): one sample clock per file");
    assert_eq!(r.report.samples, 2);
}

#[test]
fn errors_name_the_line() {
    let text = two_segments().replace("97,0\t2,5", "97,0\tabc");
    let (_d, p) = file("bad.lvm", &text);
    let r = open_all(&p);
    let e = r
        .error
        .unwrap()
        .to_string()
        .replace(&p.display().to_string(), "F");
    assert_eq!(e, "F:39: column `p_hammer_psig`: `abc` is not a number");
    assert_eq!(r.report.samples, 4, "the rows before it");
    let (_d, p) = file("x.lvm", "t_s,p\n0,1\n");
    let e = open(&p, TimeRange::ALL).err().unwrap().to_string();
    assert!(
        e.ends_with("x.lvm:1: the first line is not `LabVIEW Measurement` (not an LVM file)"),
        "{e}"
    );
    let cut: String = two_segments()
        .lines()
        .take(8)
        .map(|l| format!("{l}\n"))
        .collect();
    let (_d, p) = file("cut.lvm", &cut);
    let e = open(&p, TimeRange::ALL).err().unwrap().to_string();
    assert!(
        e.ends_with(":8: the file ends inside a header (no `***End_of_Header***`)"),
        "{e}"
    );
}

#[test]
fn time_range_and_comma_separator() {
    let text = two_segments()
        .replace(',', ".")
        .replace('\t', ",")
        .replace("Separator,Tab", "Separator,Comma");
    let (_d, p) = file("c.lvm", &text);
    let r = read_all(open(&p, TimeRange::new(Some(0.001), Some(0.002))).unwrap());
    assert!(r.error.is_none(), "{:?}", r.error);
    assert_eq!(r.t0_ns, Some(1_000_000));
    assert_eq!(r.values[0], [99.75, 98.5, 97.0]);
}
