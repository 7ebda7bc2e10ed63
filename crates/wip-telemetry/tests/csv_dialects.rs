//! CSV dialects of DAQ exports: each one read to the exact values, or refused with a message that
//! says what to do.

mod common;

use common::*;
use std::path::PathBuf;
use wip_telemetry::{open, Position, Role, TimeRange};

fn file(name: &str, bytes: &[u8]) -> (tempfile::TempDir, PathBuf) {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join(name);
    std::fs::write(&p, bytes).unwrap();
    (d, p)
}

/// The error of opening or reading `text`, with the path replaced by `F`.
fn refused(text: &[u8]) -> String {
    let (_d, p) = file("x.csv", text);
    let e = match open(&p, TimeRange::ALL) {
        Err(e) => e,
        Ok(src) => read_all(src).error.expect("an error"),
    };
    e.to_string().replace(&p.display().to_string(), "F")
}

fn read(text: &[u8]) -> ReadAll {
    let (_d, p) = file("x.csv", text);
    let r = open_all(&p);
    assert!(r.error.is_none(), "{:?}", r.error);
    r
}

const PLAIN: &str =
    "t_s,p_vent_psig,p_hammer_psig\n0.0,100.5,0.25\n0.001,101.25,-0.5\n0.002,99.75,1.0\n";

fn plain() -> ReadAll {
    read(PLAIN.as_bytes())
}

fn assert_like_plain(r: &ReadAll) {
    let p = plain();
    assert_eq!(r.header.period_ns, p.header.period_ns);
    assert_eq!(r.t0_ns, p.t0_ns);
    assert_eq!(r.values, p.values);
    assert_eq!(r.header.channels[0].unit, "psig");
}

#[test]
fn utf8_bom_is_accepted() {
    let mut b = b"\xEF\xBB\xBF".to_vec();
    b.extend(PLAIN.as_bytes());
    let r = read(&b);
    assert_like_plain(&r);
    assert_eq!(r.header.channels[0].name, "p_vent_psig");
    assert!(r.describe[0].contains("UTF-8 BOM"), "{:?}", r.describe);
}

#[test]
fn crlf_line_ends_are_accepted() {
    let r = read(PLAIN.replace('\n', "\r\n").as_bytes());
    assert_like_plain(&r);
    assert!(
        r.describe[0].ends_with("CRLF line ends"),
        "{:?}",
        r.describe
    );
}

#[test]
fn cr_only_line_ends_are_refused_with_what_to_do() {
    assert_eq!(
        refused(PLAIN.replace('\n', "\r").as_bytes()),
        "F:1: CR-only line ends: convert to LF or CRLF"
    );
    // Even when the file is longer than the longest line accepted.
    let mut big = PLAIN.replace('\n', "\r");
    while big.len() < 3 << 20 {
        big.push_str("0.003,1,2\r");
    }
    assert_eq!(
        refused(big.as_bytes()),
        "F:1: CR-only line ends: convert to LF or CRLF"
    );
}

#[test]
fn semicolon_separator_is_found_from_the_header() {
    let r = read(PLAIN.replace(',', ";").as_bytes());
    assert_like_plain(&r);
    assert_eq!(
        r.describe,
        ["CSV: separator `;`, decimal commas accepted, time column `t_s`"]
    );
}

#[test]
fn tab_separator_is_found_from_the_header() {
    let r = read(PLAIN.replace(',', "\t").as_bytes());
    assert_like_plain(&r);
    assert!(r.describe[0].starts_with("CSV: separator tab"));
}

#[test]
fn decimal_commas_with_semicolons_or_tabs() {
    let text =
        "t_s;p_vent_psig;p_hammer_psig\n0,0;100,5;0,25\n0,001;101,25;-0,5\n0,002;99,75;1,0\n";
    assert_like_plain(&read(text.as_bytes()));
    assert_like_plain(&read(text.replace(';', "\t").as_bytes()));
}

#[test]
fn decimal_commas_with_comma_separators_are_refused_with_what_to_do() {
    assert_eq!(
        refused(b"t_s,p_vent_psig\n0.0,\"100,5\"\n0.001,1\n"),
        "F:2: column `p_vent_psig`: `100,5` has a decimal comma but the separator is `,`: use a decimal point, or separate the columns with `;` or tab"
    );
}

#[test]
fn quoted_header_names_are_accepted() {
    let text = PLAIN.replacen(
        "t_s,p_vent_psig,p_hammer_psig",
        "\"t_s\",\"p_vent_psig\",\"p_hammer_psig\"",
        1,
    );
    let r = read(text.as_bytes());
    assert_like_plain(&r);
    // A quoted name may hold the separator.
    let r = read(b"t_s,\"vent, psig\",p_hammer_psig\n0,1,2\n0.001,3,4\n");
    assert_eq!(r.header.channels[0].name, "vent, psig");
}

#[test]
fn header_names_in_another_case_match() {
    let text = PLAIN.replacen(
        "t_s,p_vent_psig,p_hammer_psig",
        "T_S,P_Vent_Psig,P_HAMMER_PSIG",
        1,
    );
    let r = read(text.as_bytes());
    assert_like_plain(&r);
    let h = &r.header;
    assert_eq!(
        h.channels[0].name, "P_Vent_Psig",
        "names are kept as written"
    );
    assert_eq!(h.role_index(Role::Vent, None).unwrap(), 0);
    assert_eq!(h.role_index(Role::Hammer, None).unwrap(), 1);
    assert_eq!(h.role_index(Role::Vent, Some("p_vent_PSIG")).unwrap(), 0);
}

#[test]
fn time_in_milliseconds_is_scaled_to_seconds() {
    let r = read(b"t_ms,p_vent_psig,p_hammer_psig\n0,100.5,0.25\n1,101.25,-0.5\n2,99.75,1.0\n");
    assert_like_plain(&r);
    assert!(r.describe[0].contains("time column `t_ms` (milliseconds)"));
    for name in ["Time (ms)", "time_ms", "TIME [MS]"] {
        let text =
            format!("{name},p_vent_psig,p_hammer_psig\n0,100.5,0.25\n1,101.25,-0.5\n2,99.75,1.0\n");
        assert_like_plain(&read(text.as_bytes()));
    }
    for name in ["Time (s)", "time_s", "Time [s]"] {
        let text = PLAIN.replacen("t_s", name, 1);
        assert_like_plain(&read(text.as_bytes()));
    }
}

#[test]
fn a_time_column_without_a_unit_is_refused_with_what_to_do() {
    assert_eq!(
        refused(b"Time,p_vent_psig\n0,1\n1,2\n"),
        "F:1: no `t_s` column in the header (Time, p_vent_psig): name the time column `t_s` (seconds) or `t_ms` (milliseconds); `time_s`, `Time (s)`, `time_ms` and `Time (ms)` are also read"
    );
}

#[test]
fn extra_columns_in_any_order() {
    let r = read(b"aux,p_hammer_psig,t_s,p_vent_psig\n7,0.25,0.0,100.5\n8,-0.5,0.001,101.25\n9,1.0,0.002,99.75\n");
    let h = &r.header;
    assert_eq!(h.role_index(Role::Vent, None).unwrap(), 2);
    assert_eq!(r.values[2], plain().values[0]);
}

#[test]
fn a_dialect_error_names_its_line() {
    let e = refused(b"t_s;p_vent_psig\n0,0;1,5\n0,001;abc\n");
    assert_eq!(e, "F:3: column `p_vent_psig`: `abc` is not a number");
    let (_d, p) = file("x.csv", b"t_s;p\n0;1\n0,001;2;3\n");
    let err = open(&p, TimeRange::ALL).err().unwrap();
    assert_eq!(err.at, Position::Line(3));
    assert!(err.to_string().ends_with("expected 2 fields, found 3"));
}
