//! Test helpers: a small TDMS writer (lead-in, metadata with raw data indexes and properties,
//! contiguous and interleaved raw data, little or big endian) to build files with known values,
//! and readers that collect a source's samples.

#![allow(dead_code)]

use std::path::Path;

use wip_telemetry::{BlockSource, Header, ReadReport, TelemetryError, TimeRange};

pub const TOC_META_DATA: u32 = 1 << 1;
pub const TOC_NEW_OBJ_LIST: u32 = 1 << 2;
pub const TOC_RAW_DATA: u32 = 1 << 3;
pub const TOC_INTERLEAVED: u32 = 1 << 5;
pub const TOC_BIG_ENDIAN: u32 = 1 << 6;
pub const TOC_DAQMX: u32 = 1 << 7;
/// A segment with new metadata, a new object list and raw data.
pub const TOC_NEW: u32 = TOC_META_DATA | TOC_NEW_OBJ_LIST | TOC_RAW_DATA;

pub const F64: u32 = 10;
pub const I16: u32 = 2;
pub const I32: u32 = 3;
pub const STRING: u32 = 0x20;

/// A property value.
#[derive(Debug, Clone)]
pub enum Prop {
    Str(&'static str),
    F64(f64),
    I32(i32),
    U32(u32),
    /// Seconds since 1904 and 2^-64 fractions.
    Time(i64, u64),
}

/// An object's raw data index in a segment's metadata.
#[derive(Debug, Clone, Copy)]
pub enum Index {
    None,
    Same,
    /// Data type code and values per chunk.
    New(u32, u64),
    /// A raw index header value as is (DAQmx 0x1269, ...), with nothing after it.
    Raw(u32),
}

#[derive(Debug, Clone)]
pub struct Obj {
    pub path: String,
    pub index: Index,
    pub props: Vec<(&'static str, Prop)>,
}

pub fn obj(path: &str, index: Index, props: Vec<(&'static str, Prop)>) -> Obj {
    Obj {
        path: path.to_string(),
        index,
        props,
    }
}

/// `/'group'/'channel'`.
pub fn chan_path(group: &str, channel: &str) -> String {
    format!("/'{group}'/'{channel}'")
}

/// Little- or big-endian writer of TDMS numbers.
struct W {
    b: Vec<u8>,
    be: bool,
}

impl W {
    fn u32(&mut self, x: u32) {
        self.b.extend(if self.be {
            x.to_be_bytes()
        } else {
            x.to_le_bytes()
        });
    }
    fn u64(&mut self, x: u64) {
        self.b.extend(if self.be {
            x.to_be_bytes()
        } else {
            x.to_le_bytes()
        });
    }
    fn str(&mut self, s: &str) {
        self.u32(s.len() as u32);
        self.b.extend(s.as_bytes());
    }
}

/// Metadata bytes for a list of objects.
pub fn metadata(objects: &[Obj], be: bool) -> Vec<u8> {
    let mut w = W { b: vec![], be };
    w.u32(objects.len() as u32);
    for o in objects {
        w.str(&o.path);
        match o.index {
            Index::None => w.u32(0xFFFF_FFFF),
            Index::Same => w.u32(0),
            Index::Raw(x) => w.u32(x),
            Index::New(code, n) => {
                w.u32(20);
                w.u32(code);
                w.u32(1);
                w.u64(n);
            }
        }
        w.u32(o.props.len() as u32);
        for (k, v) in &o.props {
            w.str(k);
            match v {
                Prop::Str(s) => {
                    w.u32(0x20);
                    w.str(s);
                }
                Prop::F64(x) => {
                    w.u32(10);
                    w.b.extend(if be { x.to_be_bytes() } else { x.to_le_bytes() });
                }
                Prop::I32(x) => {
                    w.u32(3);
                    w.u32(*x as u32);
                }
                Prop::U32(x) => {
                    w.u32(7);
                    w.u32(*x);
                }
                Prop::Time(sec, frac) => {
                    w.u32(0x44);
                    if be {
                        w.u64(*sec as u64);
                        w.u64(*frac);
                    } else {
                        w.u64(*frac);
                        w.u64(*sec as u64);
                    }
                }
            }
        }
    }
    w.b
}

/// A whole segment: lead-in, metadata (if `objects` is given) and raw data.
pub fn segment(toc: u32, objects: Option<&[Obj]>, raw: &[u8]) -> Vec<u8> {
    let be = toc & TOC_BIG_ENDIAN != 0;
    let toc = if objects.is_some() {
        toc | TOC_META_DATA
    } else {
        toc & !TOC_META_DATA
    };
    let meta = objects.map_or_else(Vec::new, |o| metadata(o, be));
    lead_in(
        toc,
        4713,
        (meta.len() + raw.len()) as u64,
        meta.len() as u64,
    )
    .into_iter()
    .chain(meta)
    .chain(raw.iter().copied())
    .collect()
}

/// A lead-in with the given offsets.
pub fn lead_in(toc: u32, version: u32, next: u64, raw_off: u64) -> Vec<u8> {
    let be = toc & TOC_BIG_ENDIAN != 0;
    let mut w = W {
        b: b"TDSm".to_vec(),
        be: false,
    };
    w.u32(toc);
    w.be = be;
    w.u32(version);
    w.u64(next);
    w.u64(raw_off);
    w.b
}

/// Raw values of one channel.
#[derive(Debug, Clone)]
pub enum Col {
    F64(Vec<f64>),
    I16(Vec<i16>),
    I32(Vec<i32>),
}

impl Col {
    fn len(&self) -> usize {
        match self {
            Col::F64(v) => v.len(),
            Col::I16(v) => v.len(),
            Col::I32(v) => v.len(),
        }
    }
    fn value(&self, i: usize, be: bool) -> Vec<u8> {
        match self {
            Col::F64(v) => {
                if be {
                    v[i].to_be_bytes().to_vec()
                } else {
                    v[i].to_le_bytes().to_vec()
                }
            }
            Col::I16(v) => {
                if be {
                    v[i].to_be_bytes().to_vec()
                } else {
                    v[i].to_le_bytes().to_vec()
                }
            }
            Col::I32(v) => {
                if be {
                    v[i].to_be_bytes().to_vec()
                } else {
                    v[i].to_le_bytes().to_vec()
                }
            }
        }
    }
    pub fn slice(&self, a: usize, b: usize) -> Col {
        match self {
            Col::F64(v) => Col::F64(v[a..b].to_vec()),
            Col::I16(v) => Col::I16(v[a..b].to_vec()),
            Col::I32(v) => Col::I32(v[a..b].to_vec()),
        }
    }
}

/// One chunk of contiguous raw data: each channel's values in turn.
pub fn contiguous(cols: &[Col], be: bool) -> Vec<u8> {
    let mut b = vec![];
    for c in cols {
        for i in 0..c.len() {
            b.extend(c.value(i, be));
        }
    }
    b
}

/// One chunk of interleaved raw data: value i of every channel, for each i.
pub fn interleaved(cols: &[Col], be: bool) -> Vec<u8> {
    let mut b = vec![];
    for i in 0..cols[0].len() {
        for c in cols {
            b.extend(c.value(i, be));
        }
    }
    b
}

/// Every block of a source: (first time, samples per channel), the report, and the error that
/// ended it.
pub struct ReadAll {
    pub header: Header,
    pub t0_ns: Option<i64>,
    pub values: Vec<Vec<f64>>,
    pub report: ReadReport,
    pub error: Option<TelemetryError>,
    pub describe: Vec<String>,
}

pub fn read_all(mut src: Box<dyn BlockSource>) -> ReadAll {
    let header = src.header().clone();
    let mut values = vec![Vec::new(); header.channels.len()];
    let mut t0_ns = None;
    let mut next_t = None;
    let error = loop {
        match src.next_block() {
            Ok(Some(b)) => {
                t0_ns.get_or_insert(b.t0_ns);
                if let Some(t) = next_t {
                    assert_eq!(b.t0_ns, t, "blocks follow each other without gaps");
                }
                next_t = Some(b.t0_ns + b.len() as i64 * header.period_ns as i64);
                for (v, x) in values.iter_mut().zip(b.values) {
                    v.extend(x);
                }
            }
            Ok(None) => break None,
            Err(e) => break Some(e),
        }
    };
    ReadAll {
        header,
        t0_ns,
        values,
        report: src.report().clone(),
        error,
        describe: src.describe(),
    }
}

/// The whole file read in the profile's blocks; read again in blocks of 3 and of 4096 samples
/// ([`BlockSource::set_block_len`]), which must give the same samples, report (but for the
/// count of blocks), description and error.
pub fn open_all(path: &Path) -> ReadAll {
    let r = read_all(wip_telemetry::open(path, TimeRange::ALL).unwrap());
    for len in [3, 4096] {
        let mut src = wip_telemetry::open(path, TimeRange::ALL).unwrap();
        src.set_block_len(len);
        let o = read_all(src);
        let err = |r: &ReadAll| r.error.as_ref().map(|e| e.to_string());
        assert_eq!(err(&o), err(&r), "{len}-sample blocks");
        assert_eq!(o.t0_ns, r.t0_ns, "{len}-sample blocks");
        assert!(
            o.values.len() == r.values.len()
                && o.values.iter().zip(&r.values).all(|(a, b)| same(a, b)),
            "{len}-sample blocks: other samples"
        );
        assert_eq!(
            ReadReport {
                blocks: 0,
                ..o.report.clone()
            },
            ReadReport {
                blocks: 0,
                ..r.report.clone()
            },
            "{len}-sample blocks"
        );
        assert_eq!(o.describe, r.describe, "{len}-sample blocks");
    }
    r
}

/// Bitwise equality (NaN equals NaN).
pub fn same(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()))
}
