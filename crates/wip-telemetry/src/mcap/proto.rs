//! The protobuf message encoding of the `wip.telemetry` MCAP profile: the `wip.SampleBlock`
//! message and its schema, written and read with a small hand-written codec of the protobuf wire
//! format (no code generation, no `protoc`).
//!
//! ```proto
//! syntax = "proto3";
//! package wip;
//! import "google/protobuf/timestamp.proto";
//! message SampleBlock {
//!   google.protobuf.Timestamp timestamp = 1;  // the first sample's time
//!   uint64 sample_period_ns = 2;
//!   repeated double values = 3;               // packed; NaN is a dropout
//! }
//! ```
//!
//! The schema's data is a `FileDescriptorSet` holding `wip/sample_block.proto` and the
//! `google/protobuf/timestamp.proto` it imports (Foxglove's convention for protobuf schemas in
//! MCAP, what the official `mcap-protobuf-support` decoder reads).
//!
//! Reading follows the protobuf rules a conformant parser must: fields in any order, unknown
//! fields skipped, a repeated field packed or not, the last value of a repeated scalar field
//! kept, absent fields at their defaults. It never panics: a malformed message is an error
//! naming what is wrong, and the number of values is capped before anything is allocated.

/// The MCAP schema encoding and message encoding.
pub const ENCODING: &str = "protobuf";

/// A decoded block.
#[derive(Debug, Clone, PartialEq)]
pub struct SampleBlock {
    pub seconds: i64,
    pub nanos: i32,
    pub sample_period_ns: u64,
    pub values: Vec<f64>,
}

// Wire types.
const VARINT: u8 = 0;
const FIXED64: u8 = 1;
const LEN: u8 = 2;
const FIXED32: u8 = 5;

fn put_varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

fn put_tag(out: &mut Vec<u8>, field: u32, wire: u8) {
    put_varint(out, ((field as u64) << 3) | wire as u64);
}

fn put_bytes(out: &mut Vec<u8>, field: u32, bytes: &[u8]) {
    put_tag(out, field, LEN);
    put_varint(out, bytes.len() as u64);
    out.extend_from_slice(bytes);
}

fn put_str(out: &mut Vec<u8>, field: u32, s: &str) {
    put_bytes(out, field, s.as_bytes());
}

fn put_uint(out: &mut Vec<u8>, field: u32, v: u64) {
    put_tag(out, field, VARINT);
    put_varint(out, v);
}

/// Append the encoding of one block to `out`: the timestamp of the first sample (`t_ns` since
/// the file's epoch, at least 0), the period and the values (NaN for a dropout). Zero fields are
/// omitted, as proto3 does.
pub fn encode(out: &mut Vec<u8>, t_ns: i64, sample_period_ns: u64, values: &[f64]) {
    let (sec, nsec) = (
        t_ns.div_euclid(1_000_000_000),
        t_ns.rem_euclid(1_000_000_000),
    );
    let mut ts = Vec::with_capacity(16);
    if sec != 0 {
        put_uint(&mut ts, 1, sec as u64);
    }
    if nsec != 0 {
        put_uint(&mut ts, 2, nsec as u64);
    }
    put_bytes(out, 1, &ts);
    if sample_period_ns != 0 {
        put_uint(out, 2, sample_period_ns);
    }
    if !values.is_empty() {
        put_tag(out, 3, LEN);
        put_varint(out, 8 * values.len() as u64);
        out.reserve(8 * values.len());
        for v in values {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
}

/// A reader over a message's bytes.
struct Wire<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Wire<'a> {
    fn varint(&mut self) -> Result<u64, String> {
        let mut v: u64 = 0;
        for shift in (0..70).step_by(7) {
            let Some(&byte) = self.b.get(self.at) else {
                return Err(format!("a varint runs past the end at byte {}", self.at));
            };
            self.at += 1;
            if shift == 63 && byte > 1 {
                return Err(format!(
                    "a varint overflows 64 bits at byte {}",
                    self.at - 1
                ));
            }
            v |= ((byte & 0x7f) as u64) << shift;
            if byte < 0x80 {
                return Ok(v);
            }
        }
        Err(format!(
            "a varint is longer than 10 bytes at byte {}",
            self.at
        ))
    }

    fn take(&mut self, n: u64) -> Result<&'a [u8], String> {
        let end = usize::try_from(n)
            .ok()
            .and_then(|n| self.at.checked_add(n))
            .filter(|&e| e <= self.b.len())
            .ok_or_else(|| {
                format!(
                    "a field of {n} bytes at byte {} runs past the message's {} bytes",
                    self.at,
                    self.b.len()
                )
            })?;
        let s = &self.b[self.at..end];
        self.at = end;
        Ok(s)
    }

    fn done(&self) -> bool {
        self.at >= self.b.len()
    }

    /// The next field's number and wire type.
    fn tag(&mut self) -> Result<(u64, u8), String> {
        let at = self.at;
        let t = self.varint()?;
        let (field, wire) = (t >> 3, (t & 7) as u8);
        if field == 0 {
            return Err(format!("field number 0 at byte {at}"));
        }
        Ok((field, wire))
    }

    /// Skip a field of an unknown number.
    fn skip(&mut self, wire: u8) -> Result<(), String> {
        match wire {
            VARINT => self.varint().map(drop),
            FIXED64 => self.take(8).map(drop),
            LEN => {
                let n = self.varint()?;
                self.take(n).map(drop)
            }
            FIXED32 => self.take(4).map(drop),
            w => Err(format!(
                "wire type {w} (groups are not supported) at byte {}",
                self.at
            )),
        }
    }
}

fn expect(field: &str, wire: u8, want: u8) -> Result<(), String> {
    if wire == want {
        Ok(())
    } else {
        Err(format!(
            "field `{field}` has wire type {wire}, expected {want}"
        ))
    }
}

/// Decode one `wip.SampleBlock` message; at most `max_values` values.
pub fn decode(data: &[u8], max_values: usize) -> Result<SampleBlock, String> {
    decode_with(data, max_values, true).map(|(m, _)| m)
}

/// [`decode`] without the values: the message with `values` empty, and how many values it
/// holds. It checks the message as [`decode`] does and fails with the same errors.
pub fn decode_count(data: &[u8], max_values: usize) -> Result<(SampleBlock, usize), String> {
    decode_with(data, max_values, false)
}

fn decode_with(
    data: &[u8],
    max_values: usize,
    keep_values: bool,
) -> Result<(SampleBlock, usize), String> {
    let mut w = Wire { b: data, at: 0 };
    let mut count_all = 0usize;
    let mut m = SampleBlock {
        seconds: 0,
        nanos: 0,
        sample_period_ns: 0,
        values: Vec::new(),
    };
    let too_many = |n: usize| format!("more than {max_values} values in one message ({n})");
    while !w.done() {
        let (field, wire) = w.tag()?;
        match field {
            1 => {
                expect("timestamp", wire, LEN)?;
                let n = w.varint()?;
                let mut t = Wire {
                    b: w.take(n)?,
                    at: 0,
                };
                while !t.done() {
                    let (f, wt) = t.tag()?;
                    match f {
                        1 => {
                            expect("timestamp.seconds", wt, VARINT)?;
                            m.seconds = t.varint()? as i64;
                        }
                        2 => {
                            expect("timestamp.nanos", wt, VARINT)?;
                            m.nanos = t.varint()? as i32;
                        }
                        _ => t.skip(wt)?,
                    }
                }
            }
            2 => {
                expect("sample_period_ns", wire, VARINT)?;
                m.sample_period_ns = w.varint()?;
            }
            3 => match wire {
                LEN => {
                    let n = w.varint()?;
                    if n % 8 != 0 {
                        return Err(format!("packed `values` of {n} bytes, not a multiple of 8"));
                    }
                    let count = usize::try_from(n / 8).unwrap_or(usize::MAX);
                    if count_all.saturating_add(count) > max_values {
                        return Err(too_many(count_all.saturating_add(count)));
                    }
                    let bytes = w.take(n)?;
                    count_all += count;
                    if keep_values {
                        m.values.reserve(count);
                        m.values.extend(
                            bytes
                                .chunks_exact(8)
                                .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes"))),
                        );
                    }
                }
                FIXED64 => {
                    if count_all >= max_values {
                        return Err(too_many(count_all + 1));
                    }
                    let c = w.take(8)?;
                    count_all += 1;
                    if keep_values {
                        m.values
                            .push(f64::from_le_bytes(c.try_into().expect("8 bytes")));
                    }
                }
                _ => {
                    return Err(format!(
                        "field `values` has wire type {wire}, expected 2 or 1"
                    ))
                }
            },
            _ => w.skip(wire)?,
        }
    }
    Ok((m, count_all))
}

/// The name of a `FieldDescriptorProto.Type`.
fn type_name(ty: u64) -> &'static str {
    match ty {
        1 => "double",
        2 => "float",
        3 => "int64",
        4 => "uint64",
        5 => "int32",
        6 => "fixed64",
        7 => "fixed32",
        8 => "bool",
        9 => "string",
        10 => "group",
        11 => "message",
        12 => "bytes",
        13 => "uint32",
        14 => "enum",
        15 => "sfixed32",
        16 => "sfixed64",
        17 => "sint32",
        18 => "sint64",
        _ => "unknown",
    }
}

/// The length-delimited fields `number` of the message `b`, and whether it parsed.
fn len_fields(b: &[u8], number: u64) -> Result<Vec<&[u8]>, String> {
    let mut w = Wire { b, at: 0 };
    let mut out = Vec::new();
    while !w.done() {
        let (f, wt) = w.tag()?;
        if f == number && wt == LEN {
            let n = w.varint()?;
            out.push(w.take(n)?);
        } else {
            w.skip(wt)?;
        }
    }
    Ok(out)
}

/// The varint field `number` of the message `b` (its last value), if present.
fn varint_field(b: &[u8], number: u64) -> Result<Option<u64>, String> {
    let mut w = Wire { b, at: 0 };
    let mut v = None;
    while !w.done() {
        let (f, wt) = w.tag()?;
        if f == number && wt == VARINT {
            v = Some(w.varint()?);
        } else {
            w.skip(wt)?;
        }
    }
    Ok(v)
}

fn text_field(b: &[u8], number: u64) -> Result<String, String> {
    Ok(len_fields(b, number)?
        .last()
        .map(|t| String::from_utf8_lossy(t).into_owned())
        .unwrap_or_default())
}

/// Check a protobuf schema's data (a `FileDescriptorSet`) against the profile's message: it must
/// declare `wip.SampleBlock` with field 1 a `google.protobuf.Timestamp`, field 2 a `uint64` and
/// field 3 a `repeated double`, what [`decode`] reads. The error names the field and what it
/// declares instead.
pub fn check_schema(data: &[u8]) -> Result<(), String> {
    let bad = |e: String| format!("its descriptor does not parse ({e})");
    for file in len_fields(data, 1).map_err(bad)? {
        if text_field(file, 2).map_err(bad)? != "wip" {
            continue;
        }
        for msg in len_fields(file, 4).map_err(bad)? {
            if text_field(msg, 1).map_err(bad)? != "SampleBlock" {
                continue;
            }
            let fields = len_fields(msg, 2).map_err(bad)?;
            let want: [(u64, &str, u64, bool); 3] = [
                (1, "timestamp", TYPE_MESSAGE, false),
                (2, "sample_period_ns", TYPE_UINT64, false),
                (3, "values", TYPE_DOUBLE, true),
            ];
            for (number, name, ty, repeated) in want {
                let Some(f) = fields
                    .iter()
                    .find(|f| varint_field(f, 3).ok().flatten() == Some(number))
                else {
                    return Err(format!("it declares no field {number} (`{name}`)"));
                };
                let got_ty = varint_field(f, 5).map_err(bad)?.unwrap_or(0);
                let got_rep = varint_field(f, 4).map_err(bad)? == Some(LABEL_REPEATED);
                let type_ok = got_ty == ty
                    && (ty != TYPE_MESSAGE
                        || text_field(f, 6).map_err(bad)?.trim_start_matches('.')
                            == "google.protobuf.Timestamp");
                if !type_ok || got_rep != repeated {
                    let declared = format!(
                        "{}{}",
                        if got_rep { "repeated " } else { "" },
                        if got_ty == TYPE_MESSAGE {
                            text_field(f, 6).map_err(bad)?
                        } else {
                            type_name(got_ty).to_string()
                        }
                    );
                    let expected = match number {
                        1 => "google.protobuf.Timestamp",
                        2 => "uint64",
                        _ => "repeated double",
                    };
                    return Err(format!(
                        "it declares field {number} (`{}`) as {declared}; the profile's is {expected} (write the values as {expected}, or convert the file)",
                        text_field(f, 1).map_err(bad)?
                    ));
                }
            }
            return Ok(());
        }
    }
    Err("its descriptor has no message `wip.SampleBlock`".into())
}

// The schema: descriptor.proto's field numbers and enum values.
const LABEL_OPTIONAL: u64 = 1;
const LABEL_REPEATED: u64 = 3;
const TYPE_DOUBLE: u64 = 1;
const TYPE_INT64: u64 = 3;
const TYPE_UINT64: u64 = 4;
const TYPE_INT32: u64 = 5;
const TYPE_MESSAGE: u64 = 11;

/// A `FieldDescriptorProto`.
fn field(
    name: &str,
    json: &str,
    number: u64,
    label: u64,
    ty: u64,
    type_name: Option<&str>,
    packed: bool,
) -> Vec<u8> {
    let mut f = Vec::new();
    put_str(&mut f, 1, name);
    put_uint(&mut f, 3, number);
    put_uint(&mut f, 4, label);
    put_uint(&mut f, 5, ty);
    if let Some(t) = type_name {
        put_str(&mut f, 6, t);
    }
    if packed {
        let mut opts = Vec::new();
        put_uint(&mut opts, 2, 1); // FieldOptions.packed = true
        put_bytes(&mut f, 8, &opts);
    }
    put_str(&mut f, 10, json);
    f
}

/// A `FileDescriptorProto` with one message.
fn file(name: &str, package: &str, deps: &[&str], message: &str, fields: &[Vec<u8>]) -> Vec<u8> {
    let mut msg = Vec::new();
    put_str(&mut msg, 1, message);
    for f in fields {
        put_bytes(&mut msg, 2, f);
    }
    let mut out = Vec::new();
    put_str(&mut out, 1, name);
    put_str(&mut out, 2, package);
    for d in deps {
        put_str(&mut out, 3, d);
    }
    put_bytes(&mut out, 4, &msg);
    put_str(&mut out, 12, "proto3");
    out
}

/// `wip/sample_block.proto` with `values` of type `values_ty` and label `values_label` (the
/// profile's: `TYPE_DOUBLE`, `LABEL_REPEATED`).
fn sample_block_file(values_ty: u64, values_label: u64) -> Vec<u8> {
    file(
        "wip/sample_block.proto",
        "wip",
        &["google/protobuf/timestamp.proto"],
        "SampleBlock",
        &[
            field(
                "timestamp",
                "timestamp",
                1,
                LABEL_OPTIONAL,
                TYPE_MESSAGE,
                Some(".google.protobuf.Timestamp"),
                false,
            ),
            field(
                "sample_period_ns",
                "samplePeriodNs",
                2,
                LABEL_OPTIONAL,
                TYPE_UINT64,
                None,
                false,
            ),
            field("values", "values", 3, values_label, values_ty, None, true),
        ],
    )
}

/// The schema data: a `FileDescriptorSet` of `wip/sample_block.proto` and
/// `google/protobuf/timestamp.proto`.
pub fn file_descriptor_set() -> Vec<u8> {
    let timestamp = file(
        "google/protobuf/timestamp.proto",
        "google.protobuf",
        &[],
        "Timestamp",
        &[
            field(
                "seconds",
                "seconds",
                1,
                LABEL_OPTIONAL,
                TYPE_INT64,
                None,
                false,
            ),
            field("nanos", "nanos", 2, LABEL_OPTIONAL, TYPE_INT32, None, false),
        ],
    );
    let block = sample_block_file(TYPE_DOUBLE, LABEL_REPEATED);
    let mut set = Vec::new();
    put_bytes(&mut set, 1, &timestamp);
    put_bytes(&mut set, 1, &block);
    set
}

#[cfg(test)]
mod tests {

    /// Our own descriptor is the profile's; one whose `values` are `repeated float` (which the
    /// official decoder reads as floats) is refused naming the field.
    #[test]
    fn the_descriptor_is_checked_field_by_field() {
        assert_eq!(check_schema(&file_descriptor_set()), Ok(()));
        let with_values = |ty: u64, label: u64| {
            let mut set = Vec::new();
            put_bytes(&mut set, 1, &sample_block_file(ty, label));
            set
        };
        assert_eq!(
            check_schema(&with_values(TYPE_DOUBLE, LABEL_REPEATED)),
            Ok(())
        );
        assert_eq!(
            check_schema(&with_values(2, LABEL_REPEATED)),
            Err("it declares field 3 (`values`) as repeated float; the profile's is repeated double (write the values as repeated double, or convert the file)".into())
        );
        assert_eq!(
            check_schema(&with_values(TYPE_DOUBLE, LABEL_OPTIONAL)),
            Err("it declares field 3 (`values`) as double; the profile's is repeated double (write the values as repeated double, or convert the file)".into())
        );
        let e = check_schema(b"\x0a\x05\x12").unwrap_err();
        assert!(e.starts_with("its descriptor does not parse ("), "{e}");
        assert_eq!(
            check_schema(&[]),
            Err("its descriptor has no message `wip.SampleBlock`".into())
        );
    }

    use super::*;

    #[test]
    fn round_trip_with_dropouts_and_extremes() {
        let values = [
            0.0,
            -0.0,
            1.5,
            f64::NAN,
            f64::MAX,
            f64::MIN_POSITIVE,
            -7.25e-300,
        ];
        for t_ns in [0, 1, 999_999_999, 1_000_000_000, 1_734_000_000_123_456_789] {
            let mut b = Vec::new();
            encode(&mut b, t_ns, 20_000, &values);
            let m = decode(&b, 1000).unwrap();
            assert_eq!(
                m.seconds * 1_000_000_000 + m.nanos as i64,
                t_ns,
                "timestamp of {t_ns}"
            );
            assert_eq!(m.sample_period_ns, 20_000);
            assert_eq!(m.values.len(), values.len());
            for (a, b) in m.values.iter().zip(&values) {
                assert_eq!(a.to_bits(), b.to_bits());
            }
        }
    }

    /// The bytes of a message as protoc's encoder writes it for
    /// `{timestamp {seconds: 2 nanos: 5} sample_period_ns: 1000 values: [1.0, NaN]}`.
    #[test]
    fn known_bytes() {
        let mut b = Vec::new();
        encode(&mut b, 2_000_000_005, 1000, &[1.0, f64::NAN]);
        let mut want = vec![
            0x0a, 0x04, 0x08, 0x02, 0x10, 0x05, 0x10, 0xe8, 0x07, 0x1a, 0x10,
        ];
        want.extend_from_slice(&1.0f64.to_le_bytes());
        want.extend_from_slice(&f64::NAN.to_le_bytes());
        assert_eq!(b, want);
    }

    #[test]
    fn unpacked_values_unknown_fields_and_any_order() {
        let mut b = Vec::new();
        put_uint(&mut b, 2, 500); // period first
        put_tag(&mut b, 3, FIXED64);
        b.extend_from_slice(&2.5f64.to_le_bytes());
        put_str(&mut b, 9, "an unknown field");
        put_tag(&mut b, 15, FIXED32);
        b.extend_from_slice(&[1, 2, 3, 4]);
        put_tag(&mut b, 3, FIXED64);
        b.extend_from_slice(&(-1.0f64).to_le_bytes());
        let m = decode(&b, 10).unwrap();
        assert_eq!((m.seconds, m.nanos, m.sample_period_ns), (0, 0, 500));
        assert_eq!(m.values, vec![2.5, -1.0]);
    }

    #[test]
    fn hostile_messages_are_errors() {
        let cases: Vec<(Vec<u8>, &str)> = vec![
            (vec![0x1a, 0x07, 0, 0, 0, 0, 0, 0, 0], "not a multiple of 8"),
            (vec![0x1a, 0x10, 0, 0], "runs past the message"),
            (
                vec![
                    0x1a, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x01,
                ],
                "not a multiple of 8",
            ),
            (
                vec![
                    0x10, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x7f,
                ],
                "overflows",
            ),
            (vec![0x10, 0x80], "past the end"),
            (vec![0x00], "field number 0"),
            (vec![0x0b], "wire type 3"),
            (vec![0x12, 0x01, 0x00], "`sample_period_ns` has wire type 2"),
        ];
        for (bytes, want) in cases {
            let e = decode(&bytes, 1 << 20).unwrap_err();
            assert!(e.contains(want), "{bytes:02x?}: {e}");
        }
        // The cap applies before any allocation: a length claiming 2^40 values.
        let mut b = vec![0x1a];
        put_varint(&mut b, 8 << 40);
        let e = decode(&b, 1 << 20).unwrap_err();
        assert!(e.contains("more than 1048576 values"), "{e}");
    }

    /// The descriptor set parses as protobuf and names the files and the message.
    #[test]
    fn descriptor_set_structure() {
        let set = file_descriptor_set();
        let mut w = Wire { b: &set, at: 0 };
        let mut names = vec![];
        while !w.done() {
            let (f, wt) = w.tag().unwrap();
            assert_eq!((f, wt), (1, LEN));
            let n = w.varint().unwrap();
            let mut file = Wire {
                b: w.take(n).unwrap(),
                at: 0,
            };
            while !file.done() {
                let (f, wt) = file.tag().unwrap();
                if f == 1 {
                    let n = file.varint().unwrap();
                    names.push(String::from_utf8(file.take(n).unwrap().to_vec()).unwrap());
                } else {
                    file.skip(wt).unwrap();
                }
            }
        }
        assert_eq!(
            names,
            ["google/protobuf/timestamp.proto", "wip/sample_block.proto"]
        );
    }
}
