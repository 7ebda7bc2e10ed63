//! The TDMS reader on files built byte by byte (`common::segment`): values compared exactly with
//! those written, through incremental metadata, interleaved and big-endian segments, several
//! chunks per segment, scaled integers; and one test per fault, with the exact message and the
//! samples recovered before it.

mod common;

use common::*;
use std::path::{Path, PathBuf};
use wip_telemetry::tdms::TdmsSource;
use wip_telemetry::{open, Format, Position, Role, TimeRange};

const N: usize = 33;

fn pv() -> Vec<f64> {
    (0..N)
        .map(|i| 100.0 + i as f64 * 0.37 - (i * i) as f64 * 1e-3)
        .collect()
}

fn ph_raw() -> Vec<i16> {
    (0..N)
        .map(|i| ((i as i32 * 731) % 4000 - 2000) as i16)
        .collect()
}

/// The scaled values, as the reader must compute them: `slope * x + intercept`.
fn ph() -> Vec<f64> {
    ph_raw().iter().map(|&x| x as f64 * 0.01 + -1.5).collect()
}

fn pv_path() -> String {
    chan_path("Pressures", "PV")
}

fn ph_path() -> String {
    chan_path("Pressures", "PH")
}

fn waveform(unit: &'static str) -> Vec<(&'static str, Prop)> {
    vec![
        ("wf_increment", Prop::F64(1e-3)),
        ("wf_start_time", Prop::Time(3_900_000_000, 1 << 63)),
        ("wf_start_offset", Prop::F64(0.0)),
        ("wf_samples", Prop::I32(5)),
        ("unit_string", Prop::Str(unit)),
    ]
}

fn scaled(unit: &'static str, slope: f64, intercept: f64) -> Vec<(&'static str, Prop)> {
    let mut p = waveform(unit);
    p.extend([
        ("NI_Scaling_Status", Prop::Str("unscaled")),
        ("NI_Number_Of_Scales", Prop::U32(1)),
        ("NI_Scale[0]_Scale_Type", Prop::Str("Linear")),
        ("NI_Scale[0]_Linear_Slope", Prop::F64(slope)),
        ("NI_Scale[0]_Linear_Y_Intercept", Prop::F64(intercept)),
        ("NI_Scale[0]_Linear_Input_Source", Prop::U32(0xFFFF_FFFF)),
    ]);
    p
}

fn cols(a: usize, b: usize) -> Vec<Col> {
    vec![
        Col::F64(pv()[a..b].to_vec()),
        Col::I16(ph_raw()[a..b].to_vec()),
    ]
}

/// Seven segments: new list with two contiguous chunks; raw data reusing the metadata;
/// incremental metadata with interleaved chunks; "same index as before", contiguous; a
/// big-endian segment with a new list; a metadata-only segment; raw data again.
fn segments() -> Vec<Vec<u8>> {
    let first = [
        obj("/", Index::None, vec![("name", Prop::Str("rig test"))]),
        obj("/'Pressures'", Index::None, vec![]),
        obj(&pv_path(), Index::New(F64, 5), waveform("psig")),
        obj(&ph_path(), Index::New(I16, 5), scaled("psig", 0.01, -1.5)),
    ];
    let mut raw0 = contiguous(&cols(0, 5), false);
    raw0.extend(contiguous(&cols(5, 10), false));
    let incremental = [
        obj(
            &pv_path(),
            Index::New(F64, 4),
            vec![("note", Prop::Str("x"))],
        ),
        obj(&ph_path(), Index::New(I16, 4), vec![]),
    ];
    let mut raw2 = interleaved(&cols(15, 19), false);
    raw2.extend(interleaved(&cols(19, 23), false));
    let same = [
        obj(&pv_path(), Index::Same, vec![]),
        obj(&ph_path(), Index::Same, vec![]),
    ];
    let be_list = [
        obj(&pv_path(), Index::New(F64, 3), vec![]),
        obj(&ph_path(), Index::New(I16, 3), vec![]),
    ];
    let raw4 = contiguous(&cols(27, 30), true);
    vec![
        segment(TOC_NEW, Some(&first), &raw0),
        segment(TOC_RAW_DATA, None, &contiguous(&cols(10, 15), false)),
        segment(
            TOC_META_DATA | TOC_RAW_DATA | TOC_INTERLEAVED,
            Some(&incremental),
            &raw2,
        ),
        segment(
            TOC_META_DATA | TOC_RAW_DATA,
            Some(&same),
            &contiguous(&cols(23, 27), false),
        ),
        segment(TOC_NEW | TOC_BIG_ENDIAN, Some(&be_list), &raw4),
        segment(
            TOC_META_DATA,
            Some(&[obj("/", Index::None, vec![("author", Prop::Str("t"))])]),
            &[],
        ),
        segment(TOC_RAW_DATA, None, &contiguous(&cols(30, 33), false)),
    ]
}

fn write(dir: &Path, name: &str, segs: &[Vec<u8>]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, segs.concat()).unwrap();
    p
}

#[test]
fn values_exactly_as_written_through_every_segment_kind() {
    let d = tempfile::tempdir().unwrap();
    // Recognised by its lead-in, whatever the name.
    let p = write(d.path(), "rig.dat", &segments());
    assert_eq!(Format::sniff(&p).unwrap(), Format::Tdms);
    let r = open_all(&p);
    assert!(r.error.is_none(), "{:?}", r.error);
    let h = &r.header;
    assert_eq!(h.period_ns, 1_000_000);
    let names: Vec<_> = h.channels.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["Pressures/PV", "Pressures/PH"]);
    assert_eq!(h.channels[0].topic, "/Pressures/PV");
    assert_eq!(h.channels[1].unit, "psig");
    assert_eq!(r.t0_ns, Some(0));
    assert!(same(&r.values[0], &pv()), "{:?}", r.values[0]);
    assert!(same(&r.values[1], &ph()), "{:?}", r.values[1]);
    assert_eq!(r.report.samples, N as u64);
    assert_eq!(r.report.dropouts, 0);
    assert_eq!(
        h.comments,
        [
            "tdms name: rig test",
            "tdms wf_start_time: 2027-08-01T21:20:00.500000000Z (t = 0)"
        ]
    );
    assert_eq!(
        r.describe,
        [
            "TDMS version 4713: 7 segments read (1 interleaved, 1 big-endian); rate 1000 Hz from wf_increment",
            "TDMS group `Pressures`: PV [psig] f64, PH [psig] i16 scaled 0.01·x + -1.5"
        ]
    );
    // Bare channel names map the drill's channels.
    assert_eq!(h.role_index(Role::Vent, Some("PV")).unwrap(), 0);
    assert_eq!(h.role_index(Role::Hammer, Some("Pressures/PH")).unwrap(), 1);
    assert_eq!(
        h.role_index(Role::Hammer, Some("/Pressures/PH")).unwrap(),
        1
    );
}

#[test]
fn time_range_and_convert_to_csv_keep_the_values() {
    let d = tempfile::tempdir().unwrap();
    let p = write(d.path(), "rig.tdms", &segments());
    let r = read_all(open(&p, TimeRange::new(Some(0.012), Some(0.020))).unwrap());
    assert_eq!(r.t0_ns, Some(12_000_000));
    assert!(same(&r.values[0], &pv()[12..21]));
    assert!(same(&r.values[1], &ph()[12..21]));
    // Written as CSV and read back: the same numbers.
    let mut src = open(&p, TimeRange::ALL).unwrap();
    let out = d.path().join("rig.csv");
    let mut sink = wip_telemetry::Sink::create(&out, src.header()).unwrap();
    while let Some(b) = src.next_block().unwrap() {
        sink.write_block(&b).unwrap();
    }
    sink.finish().unwrap();
    let back = open_all(&out);
    assert!(same(&back.values[1], &ph()));
    assert_eq!(back.header.channels[0].name, "Pressures/PV");
    // TDMS and LVM are read, not written.
    let e = wip_telemetry::Sink::create(&d.path().join("x.tdms"), src.header())
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.ends_with("x.tdms: TDMS is read, not written (write .csv or .mcap)"),
        "{e}"
    );
}

#[test]
fn standard_names_match_in_any_group_and_ambiguity_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let objs = [
        obj(
            &chan_path("Rig", "p_vent_psig"),
            Index::New(F64, 3),
            waveform("psig"),
        ),
        obj(&chan_path("A", "x"), Index::New(F64, 3), waveform("psig")),
        obj(&chan_path("B", "x"), Index::New(F64, 3), waveform("psig")),
    ];
    let c = Col::F64(vec![1.0, 2.0, 3.0]);
    let raw = contiguous(&[c.clone(), c.clone(), c], false);
    let p = write(d.path(), "g.tdms", &[segment(TOC_NEW, Some(&objs), &raw)]);
    let h = open_all(&p).header;
    assert_eq!(h.role_index(Role::Vent, None).unwrap(), 0);
    let e = h
        .role_index(Role::Hammer, Some("x"))
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "hammer-pressure channel: `x` matches several channels (A/x, B/x): give the full name"
    );
    assert_eq!(h.role_index(Role::Hammer, Some("B/x")).unwrap(), 2);
}

/// Two channels of 300 000 samples: more than one piece per chunk, both layouts.
#[test]
fn large_chunks_are_read_in_pieces() {
    let d = tempfile::tempdir().unwrap();
    let n = 300_000;
    let a: Vec<f64> = (0..n).map(|i| (i as f64 * 0.001).sin()).collect();
    let b: Vec<i16> = (0..n).map(|i| (i % 30_000) as i16).collect();
    let objs = [
        obj(
            &chan_path("G", "a"),
            Index::New(F64, n as u64),
            waveform("psig"),
        ),
        obj(
            &chan_path("G", "b"),
            Index::New(I16, n as u64),
            scaled("N", 0.5, 3.0),
        ),
    ];
    let cs = [Col::F64(a.clone()), Col::I16(b.clone())];
    let p = write(
        d.path(),
        "big.tdms",
        &[
            segment(TOC_NEW, Some(&objs), &contiguous(&cs, false)),
            segment(
                TOC_RAW_DATA | TOC_INTERLEAVED,
                None,
                &interleaved(&cs, false),
            ),
        ],
    );
    let r = open_all(&p);
    assert!(r.error.is_none(), "{:?}", r.error);
    let want_b: Vec<f64> = b.iter().map(|&x| x as f64 * 0.5 + 3.0).collect();
    assert!(same(&r.values[0][..n], &a) && same(&r.values[0][n..], &a));
    assert!(same(&r.values[1][..n], &want_b) && same(&r.values[1][n..], &want_b));
    assert_eq!(r.report.samples, 2 * n as u64);
}

fn message(p: &Path, r: &ReadAll) -> String {
    let e = r.error.as_ref().expect("an error");
    e.to_string().replace(&p.display().to_string(), "F")
}

#[test]
fn truncated_segment_gives_the_complete_prefix_then_the_error() {
    let d = tempfile::tempdir().unwrap();
    let segs = segments();
    let whole = segs.concat();
    let start2: usize = segs[..2].iter().map(Vec::len).sum();
    // Cut segment 2 (interleaved, 2 chunks of 4 rows of 10 bytes) after 6 rows and a half.
    let meta2 = segs[2].len() - 80;
    let cut = start2 + meta2 + 65;
    let p = d.path().join("cut.tdms");
    std::fs::write(&p, &whole[..cut]).unwrap();
    let r = open_all(&p);
    assert_eq!(
        message(&p, &r),
        format!(
            "F (byte {start2}): segment 2 ends at byte {} but the file has {cut} bytes (truncated)",
            start2 + segs[2].len()
        )
    );
    assert_eq!(r.error.as_ref().unwrap().at, Position::Byte(start2 as u64));
    assert_eq!(
        r.report.samples,
        15 + 6,
        "two segments and the 6 whole rows"
    );
    assert!(same(&r.values[0], &pv()[..21]));
    assert!(same(&r.values[1], &ph()[..21]));
    // A contiguous segment cut in its second channel: only what both channels have.
    let cut = segs[0].len() - 3;
    std::fs::write(&p, &whole[..cut]).unwrap();
    let r = open_all(&p);
    assert_eq!(
        r.report.samples, 8,
        "the first chunk and the 3 values PH has of the second"
    );
    assert!(message(&p, &r).contains("segment 0 ends at byte"));
}

#[test]
fn bad_lead_in_tag_after_good_segments() {
    let d = tempfile::tempdir().unwrap();
    let mut segs = segments();
    segs[3][..4].copy_from_slice(b"TDSx");
    let p = write(d.path(), "tag.tdms", &segs);
    let r = open_all(&p);
    let at: usize = segs[..3].iter().map(Vec::len).sum();
    assert_eq!(
        message(&p, &r),
        format!("F (byte {at}): segment 3: lead-in tag `TDSx` is not `TDSm` (not a TDMS file, or damaged here)")
    );
    assert_eq!(r.report.samples, 23);
    // An index file is named as such.
    let mut idx = segments()[0].clone();
    idx[..4].copy_from_slice(b"TDSh");
    let p = write(d.path(), "x.tdms_index", &[idx]);
    let e = open(&p, TimeRange::ALL).err().unwrap().to_string();
    assert!(
        e.ends_with("(byte 0): a TDMS index file (`TDSh`): open the .tdms file it indexes"),
        "{e}"
    );
}

#[test]
fn absurd_lengths_are_refused_with_the_segment_offset() {
    let d = tempfile::tempdir().unwrap();
    let mut segs = segments();
    // Segment 1's raw data offset (metadata length) of 1 TiB.
    segs[1][20..28].copy_from_slice(&(1u64 << 40).to_le_bytes());
    let p = write(d.path(), "absurd.tdms", &segs);
    let r = open_all(&p);
    let at = segs[0].len();
    assert_eq!(
        message(&p, &r),
        format!("F (byte {at}): segment 1: metadata length 1099511627776 bytes is over the 67108864-byte limit (a damaged length)")
    );
    assert_eq!(r.report.samples, 10);
    // A raw data offset past the next segment offset.
    let mut segs = segments();
    segs[1][20..28].copy_from_slice(&(1000u64).to_le_bytes());
    let p = write(d.path(), "absurd2.tdms", &segs);
    let r = open_all(&p);
    assert_eq!(
        message(&p, &r),
        format!("F (byte {at}): segment 1: raw data offset 1000 is past the next segment offset 50 (a damaged length)")
    );
    // A number of values that no file can hold.
    let objs = [obj(
        &pv_path(),
        Index::New(F64, u64::MAX / 4),
        waveform("psig"),
    )];
    let p = write(
        d.path(),
        "absurd3.tdms",
        &[segment(TOC_NEW, Some(&objs), &[0; 8])],
    );
    let e = open(&p, TimeRange::ALL).err().unwrap().to_string();
    assert!(
        e.ends_with("(byte 0): segment 0: 4611686018427387903 values per chunk is past any file (a damaged length)"),
        "{e}"
    );
}

#[test]
fn data_type_change_between_segments() {
    let d = tempfile::tempdir().unwrap();
    let mut segs = segments();
    let objs = [
        obj(&pv_path(), Index::New(I32, 5), vec![]),
        obj(&ph_path(), Index::Same, vec![]),
    ];
    segs[1] = segment(
        TOC_META_DATA | TOC_RAW_DATA,
        Some(&objs),
        &contiguous(&[Col::I32(vec![1; 5]), Col::I16(vec![1; 5])], false),
    );
    let p = write(d.path(), "type.tdms", &segs);
    let r = open_all(&p);
    let at = segs[0].len() + 28 + 4 + 4 + pv_path().len();
    assert_eq!(
        message(&p, &r),
        format!(
            "F (byte {at}): channel `Pressures/PV` changes data type from f64 to i32 in segment 1"
        )
    );
    assert_eq!(r.report.samples, 10);
}

/// A property that defines a channel's samples (its clock, unit or scale) changing in a later
/// segment is refused, naming the channel, the property and the segment; the samples before it
/// stay read. The same value stated again is no change.
#[test]
fn a_property_that_changes_in_a_later_segment_is_refused() {
    let d = tempfile::tempdir().unwrap();
    for (prop, value, from, to) in [
        ("wf_increment", Prop::F64(5e-4), "0.001", "0.0005"),
        ("unit_string", Prop::Str("kPa"), "psig", "kPa"),
    ] {
        let mut segs = segments();
        let objs = [
            obj(&pv_path(), Index::New(F64, 5), vec![(prop, value)]),
            obj(&ph_path(), Index::Same, vec![]),
        ];
        segs[1] = segment(
            TOC_META_DATA | TOC_RAW_DATA,
            Some(&objs),
            &contiguous(&cols(10, 15), false),
        );
        let p = write(d.path(), "prop.tdms", &segs);
        let r = open_all(&p);
        let m = message(&p, &r);
        assert!(
            m.contains(&format!("channel `Pressures/PV`: property `{prop}` changes from {from} to {to} in segment 1")),
            "{m}"
        );
        assert_eq!(r.report.samples, 10, "{prop}");
    }
    // Restated unchanged: read as before.
    let mut segs = segments();
    let objs = [
        obj(&pv_path(), Index::New(F64, 5), waveform("psig")),
        obj(&ph_path(), Index::Same, vec![]),
    ];
    segs[1] = segment(
        TOC_META_DATA | TOC_RAW_DATA,
        Some(&objs),
        &contiguous(&cols(10, 15), false),
    );
    let p = write(d.path(), "same.tdms", &segs);
    let r = open_all(&p);
    assert!(r.error.is_none(), "{:?}", r.error);
}

/// A channel with fewer values in a segment continues in the next one (a TDMS channel is one
/// array); at the end of the file the shorter channel is padded with dropouts.
#[test]
fn length_mismatch_in_a_segment_continues_and_pads_at_the_end() {
    let d = tempfile::tempdir().unwrap();
    let objs = [
        obj(&pv_path(), Index::New(F64, 10), waveform("psig")),
        obj(&ph_path(), Index::New(I16, 8), scaled("psig", 0.01, -1.5)),
    ];
    let s0 = segment(
        TOC_NEW,
        Some(&objs),
        &contiguous(
            &[
                Col::F64(pv()[..10].to_vec()),
                Col::I16(ph_raw()[..8].to_vec()),
            ],
            false,
        ),
    );
    let objs1 = [
        obj(&pv_path(), Index::Same, vec![]),
        obj(&ph_path(), Index::New(I16, 10), vec![]),
    ];
    let s1 = segment(
        TOC_META_DATA | TOC_RAW_DATA,
        Some(&objs1),
        &contiguous(
            &[
                Col::F64(pv()[10..20].to_vec()),
                Col::I16(ph_raw()[8..18].to_vec()),
            ],
            false,
        ),
    );
    let p = write(d.path(), "short.tdms", &[s0, s1]);
    let r = open_all(&p);
    assert!(r.error.is_none(), "{:?}", r.error);
    assert_eq!(r.report.samples, 20);
    assert_eq!(r.report.dropouts, 2);
    assert!(same(&r.values[0], &pv()[..20]));
    assert!(same(&r.values[1][..18], &ph()[..18]));
    assert!(r.values[1][18].is_nan() && r.values[1][19].is_nan());
    // A channel that falls too far behind is refused.
    let mut src = TdmsSource::open(&p, TimeRange::ALL).unwrap();
    src.set_lag_limit(1);
    let r = read_all(Box::new(src));
    assert_eq!(
        message(&p, &r),
        "F (byte 0): channel `Pressures/PH` is 2 samples behind channel `Pressures/PV` (over the 1-sample limit): its segments hold fewer values than the others'"
    );
    assert_eq!(r.report.samples, 8, "what both channels have");
}

#[test]
fn unclosed_last_segment_is_read_to_the_end_of_the_file() {
    let d = tempfile::tempdir().unwrap();
    let mut segs = segments();
    segs.truncate(2);
    segs[1][12..20].copy_from_slice(&u64::MAX.to_le_bytes());
    // Raw data to the end of the file: two chunks instead of one.
    segs[1].extend(contiguous(&cols(15, 20), false));
    let p = write(d.path(), "crash.tdms", &segs);
    let r = open_all(&p);
    assert!(r.error.is_none(), "{:?}", r.error);
    assert_eq!(r.report.samples, 20);
    assert!(
        same(&r.values[0], &pv()[..20]),
        "both chunks of the unclosed segment"
    );
    // Half a chunk more: the whole chunks, then the cut.
    segs[1].extend(&contiguous(&cols(0, 5), false)[..20]);
    let p = write(d.path(), "crash2.tdms", &segs);
    let r = open_all(&p);
    assert_eq!(r.report.samples, 20, "PH has nothing of the partial chunk");
    let msg = message(&p, &r);
    assert!(
        msg.contains("segment 1 ends at byte") && msg.ends_with("(truncated)"),
        "{msg}"
    );
}

#[test]
fn refused_channels_are_named() {
    let d = tempfile::tempdir().unwrap();
    let one = |name: &str, objs: &[Obj], raw: &[u8], toc: u32| {
        let p = write(d.path(), name, &[segment(toc, Some(objs), raw)]);
        open(&p, TimeRange::ALL)
            .err()
            .unwrap()
            .to_string()
            .replace(&p.display().to_string(), "F")
    };
    let strings = [obj(
        &chan_path("G", "note"),
        Index::New(STRING, 1),
        waveform(""),
    )];
    assert_eq!(
        one("s.tdms", &strings, &[0; 8], TOC_NEW),
        "F (byte 0): channel `G/note` has data type string: wip reads the numeric types i8, i16, i32, i64, u8, u16, u32, u64, f32 and f64 (log the channel as one of them)"
    );
    let daqmx = [obj(&chan_path("Dev1", "ai0"), Index::Raw(0x1269), vec![])];
    assert_eq!(
        one("d.tdms", &daqmx, &[], TOC_NEW | TOC_DAQMX),
        "F (byte 49): channel `Dev1/ai0` holds DAQmx raw data: log scaled data (DAQmx logging mode `Log` with scaled values, or rewrite the file with NI software)"
    );
    let mut props = scaled("psig", 1.0, 0.0);
    props.push(("NI_Scale[0]_Scale_Type", Prop::Str("Polynomial")));
    props.remove(
        props
            .iter()
            .position(|p| p.0 == "NI_Scale[0]_Scale_Type")
            .unwrap(),
    );
    let poly = [obj(&chan_path("G", "p"), Index::New(I16, 1), props)];
    assert_eq!(
        one("p.tdms", &poly, &[0; 2], TOC_NEW),
        "F (byte 0): channel `G/p`: scale NI_Scale[0] is `Polynomial`; wip applies only Linear scales: log scaled data"
    );
    let bare = [obj(&chan_path("G", "p"), Index::New(F64, 1), vec![])];
    assert_eq!(
        one("n.tdms", &bare, &[0; 8], TOC_NEW),
        "F (byte 0): channel `G/p` has no `wf_increment` (waveform timing) and the file has no time channel: log waveform data, or add a time channel `t_s`"
    );
    let mut slow = waveform("psig");
    slow[0] = ("wf_increment", Prop::F64(2e-3));
    let two = [
        obj(&chan_path("G", "a"), Index::New(F64, 1), waveform("psig")),
        obj(&chan_path("G", "b"), Index::New(F64, 1), slow),
    ];
    assert_eq!(
        one("r.tdms", &two, &[0; 16], TOC_NEW),
        "F (byte 0): channel `G/b` has sample period 2000000 ns, channel `G/a` 1000000 ns (one sample clock per file)"
    );
    let mut v = segments()[0].clone();
    v[8..12].copy_from_slice(&4711u32.to_le_bytes());
    let p = write(d.path(), "v.tdms", &[v]);
    let e = open(&p, TimeRange::ALL).err().unwrap().to_string();
    assert!(
        e.ends_with("(byte 0): segment 0: TDMS version 4711 (4712 or 4713 are read)"),
        "{e}"
    );
}

#[test]
fn a_channel_that_first_has_data_later_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let mut segs = segments();
    segs.truncate(1);
    let late = [obj(
        &chan_path("Load", "LC"),
        Index::New(F64, 1),
        waveform("N"),
    )];
    segs.push(segment(TOC_META_DATA | TOC_RAW_DATA, Some(&late), &{
        let mut r = contiguous(&cols(10, 15), false);
        r.extend(1.0f64.to_le_bytes());
        r
    }));
    // The incremental list is PV, PH, LC: LC is new.
    let p = write(d.path(), "late.tdms", &segs);
    let r = open_all(&p);
    assert_eq!(
        message(&p, &r),
        format!("F (byte {}): channel `Load/LC` first has data in segment 1: every channel must have data in the first segment with data", segs[0].len())
    );
    assert_eq!(r.report.samples, 10);
}

#[test]
fn a_time_channel_gives_the_clock_when_there_is_no_waveform_timing() {
    let d = tempfile::tempdir().unwrap();
    let t: Vec<f64> = (0..6).map(|i| 2.0 + i as f64 * 0.5e-3).collect();
    let objs = [
        obj(&chan_path("Log", "Time (s)"), Index::New(F64, 6), vec![]),
        obj(&chan_path("Log", "p_vent_psig"), Index::New(F64, 6), vec![]),
    ];
    let raw = contiguous(&[Col::F64(t.clone()), Col::F64(pv()[..6].to_vec())], false);
    let p = write(d.path(), "t.tdms", &[segment(TOC_NEW, Some(&objs), &raw)]);
    let r = open_all(&p);
    assert!(r.error.is_none(), "{:?}", r.error);
    assert_eq!(r.header.period_ns, 500_000);
    assert_eq!(r.t0_ns, Some(2_000_000_000));
    assert_eq!(r.header.channels.len(), 1);
    assert_eq!(r.header.channels[0].unit, "psig", "from the name's suffix");
    assert!(same(&r.values[0], &pv()[..6]));
    // A jump in the time channel is refused after the samples before it.
    let mut t2 = t.clone();
    t2[4] += 0.4e-3;
    let raw = contiguous(&[Col::F64(t2), Col::F64(pv()[..6].to_vec())], false);
    let p = write(d.path(), "t2.tdms", &[segment(TOC_NEW, Some(&objs), &raw)]);
    let r = open_all(&p);
    assert_eq!(
        message(&p, &r),
        "F (byte 0): channel `Log/Time (s)`: time 2.0023999999999997 at sample 4 is off the sample clock (expected 2.002 s); a TDMS time channel must not have gaps or jitter beyond 25 %: log waveform data (wf_increment)"
    );
    assert_eq!(r.report.samples, 4, "the samples before the jump");
    assert!(same(&r.values[0], &pv()[..4]));
}

/// Mutated files never panic: every outcome is samples or an error.
#[test]
fn mutations_never_panic() {
    let d = tempfile::tempdir().unwrap();
    let whole = segments().concat();
    let p = d.path().join("m.tdms");
    // WIP_MUTATIONS=N (and WIP_SEED) for a longer run.
    let runs: usize = std::env::var("WIP_MUTATIONS").map_or(3000, |s| s.parse().unwrap());
    let mut state = std::env::var("WIP_SEED").map_or(0x2545_f491_4f6c_dd1d, |s| s.parse().unwrap());
    let mut rnd = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    for _ in 0..runs {
        let mut f = whole.clone();
        for _ in 0..1 + rnd() % 4 {
            let i = (rnd() % f.len() as u64) as usize;
            match rnd() % 3 {
                0 => f[i] ^= 1 << (rnd() % 8),
                1 => f[i] = 0xFF,
                _ => f.truncate(i.max(1)),
            }
        }
        std::fs::write(&p, &f).unwrap();
        if let Ok(mut src) = open(&p, TimeRange::ALL) {
            let mut n = 0;
            while let Ok(Some(b)) = src.next_block() {
                n += b.len();
                assert!(n < 1 << 24);
            }
        }
    }
}
