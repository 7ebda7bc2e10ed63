//! The channels of a TDMS file, from its first segment with data: their names, units, linear
//! scales and data types, the clock (`wf_increment` or a time channel) and the start times.

use std::collections::HashMap;

use crate::core::block::{Channel, Header};
use crate::core::error::TdmsKind;
use crate::core::units::{time_column_factor, unit_from_name};

use super::meta::{iso_utc_ns, time_ns, Prop};
use super::objects::{Obj, Objects, INDEX_NONE};
use super::segment::{SegChan, SegPlan};
use super::types::{type_name, DataType};

/// Where a segment's values of one object go.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Slot {
    Channel(usize),
    Time,
}

/// The time channel, when it gives the clock: its name, ns per unit, scale and data type
/// code, its first time, and the values seen.
#[derive(Debug, Clone)]
pub(super) struct TimeChannel {
    pub(super) name: String,
    pub(super) factor: f64,
    pub(super) scale: Vec<(f64, f64)>,
    pub(super) code: u32,
    pub(super) t0_ns: Option<i64>,
    pub(super) seen: u64,
}

/// The channels of a file as its first segment with data defines them.
#[derive(Debug)]
pub(super) struct FileChannels {
    /// The channels, the period (0 while a time channel has still to give it) and the
    /// comments (the file's properties, the start time).
    pub(super) header: Header,
    /// Per object with data: where its values go.
    pub(super) slots: HashMap<usize, Slot>,
    /// Per channel: scale chain (slope, intercept) applied in order.
    pub(super) scales: Vec<Vec<(f64, f64)>>,
    /// Per channel: its data type code.
    pub(super) types: Vec<u32>,
    pub(super) time: Option<TimeChannel>,
    /// Per channel: time of its first sample, ns on the file's clock.
    pub(super) start_ns: Vec<i64>,
    /// Notes for the read report (starts moved onto the sample grid).
    pub(super) notes: Vec<String>,
    /// `wip inspect` lines: groups with their channels, units, types and scales.
    pub(super) describe: Vec<String>,
}

/// The clock's channel, when not every channel has `wf_increment`: the first named as a time
/// column (`t_s`, `Time` with `unit_string` `s`, ...), with its nanoseconds per unit.
fn time_channel(objects: &Objects, plan: &SegPlan) -> Result<Option<(usize, f64)>, TdmsKind> {
    let all_waveform = plan.chans.iter().all(|c| {
        objects[c.obj]
            .prop("wf_increment")
            .and_then(Prop::num)
            .is_some()
    });
    if all_waveform {
        return Ok(None);
    }
    let time_obj = plan.chans.iter().find_map(|c| {
        let o = &objects[c.obj];
        let bare = o.name.rsplit('/').next().unwrap_or("");
        let unit = o.prop("unit_string").and_then(Prop::text).unwrap_or("");
        let factor = time_column_factor(bare).or_else(|| {
            let t = bare.eq_ignore_ascii_case("time") || bare.eq_ignore_ascii_case("t");
            match unit.trim() {
                "s" if t => Some(1e9),
                "ms" if t => Some(1e6),
                _ => None,
            }
        });
        factor.map(|f| (c.obj, f))
    });
    if time_obj.is_some() {
        return Ok(time_obj);
    }
    // Named by the first channel without `wf_increment`, else by the first whose
    // `wf_increment` is not a number.
    let untimed = plan
        .chans
        .iter()
        .find(|c| objects[c.obj].prop("wf_increment").is_none())
        .or_else(|| {
            plan.chans.iter().find(|c| {
                objects[c.obj]
                    .prop("wf_increment")
                    .and_then(Prop::num)
                    .is_none()
            })
        });
    Err(TdmsKind::NoTiming {
        channel: untimed.map_or_else(String::new, |c| objects[c.obj].name.clone()),
    })
}

/// The linear scale chain that applies to object `o`: its own, else its group's, else the
/// root's.
fn scale_of(objects: &Objects, o: usize) -> Result<Vec<(f64, f64)>, TdmsKind> {
    let root = objects.iter().position(|o| o.depth == 0);
    let g = objects[o].name.split('/').next().unwrap_or("");
    let group = objects.iter().position(|x| x.depth == 1 && x.name == g);
    for p in [Some(o), group, root].into_iter().flatten() {
        match scaling(&objects[p]) {
            Ok(None) => continue,
            Ok(Some(s)) => return Ok(s),
            Err(detail) => {
                return Err(TdmsKind::Scaling {
                    channel: objects[o].name.clone(),
                    detail,
                })
            }
        }
    }
    Ok(Vec::new())
}

/// The channels, their units, scales and clock from `plan`, the first segment with data.
pub(super) fn build(objects: &Objects, plan: &SegPlan) -> Result<FileChannels, TdmsKind> {
    let time_obj = time_channel(objects, plan)?;
    let mut header = Header {
        channels: vec![],
        period_ns: 0,
        comments: vec![],
    };
    let (mut slots, mut scales, mut types, mut time) = (HashMap::new(), vec![], vec![], None);
    let mut period: Option<(u64, String)> = None;
    for c in &plan.chans {
        let o = &objects[c.obj];
        let name = o.name.clone();
        if DataType::of_code(c.code).is_none() {
            return Err(TdmsKind::UnsupportedType {
                channel: name,
                data_type: type_name(c.code),
            });
        }
        let scale = scale_of(objects, c.obj)?;
        match time_obj {
            Some((tobj, factor)) if tobj == c.obj => {
                time = Some(TimeChannel {
                    name,
                    factor,
                    scale,
                    code: c.code,
                    t0_ns: None,
                    seen: 0,
                });
                slots.insert(c.obj, Slot::Time);
                continue;
            }
            Some(_) => {}
            None => {
                let p = waveform_period(o)?;
                match &period {
                    None => period = Some((p, name.clone())),
                    Some((fp, first)) if *fp != p => {
                        return Err(TdmsKind::PeriodMismatch {
                            channel: name,
                            period_ns: p,
                            first: first.clone(),
                            file_period_ns: *fp,
                        })
                    }
                    _ => {}
                }
            }
        }
        slots.insert(c.obj, Slot::Channel(header.channels.len()));
        header.channels.push(channel(o));
        scales.push(scale);
        types.push(c.code);
    }
    if header.channels.is_empty() {
        return Err(TdmsKind::NoData);
    }
    // Start times: relative to the earliest channel; ignored unless every channel has one.
    let mut start_ns = vec![0; header.channels.len()];
    let mut notes = Vec::new();
    let mut start_origin = None;
    if time.is_none() {
        let timed: Vec<&SegChan> = plan
            .chans
            .iter()
            .filter(|c| slots.get(&c.obj) != Some(&Slot::Time))
            .collect();
        start_origin = start_times(objects, &timed, &mut start_ns)?;
        let Some((p, _)) = period else {
            return Err(TdmsKind::NoData);
        };
        header.period_ns = p;
        overlap(objects, &timed, &start_ns, p)?;
        notes = onto_grid(objects, &timed, &mut start_ns, p);
    }
    // Comments: the file's properties and the start time.
    if let Some(r) = objects.iter().find(|o| o.depth == 0) {
        for (k, v) in &r.props {
            header.comments.push(format!("tdms {k}: {}", v.show()));
        }
    }
    if let Some(origin) = start_origin {
        header.comments.push(format!(
            "tdms wf_start_time: {} (t = 0)",
            iso_utc_ns(origin)
        ));
    }
    let describe = describe_groups(&header.channels, &types, &scales);
    Ok(FileChannels {
        header,
        slots,
        scales,
        types,
        time,
        start_ns,
        notes,
        describe,
    })
}

/// The sample period of a channel with `wf_increment`, whole nanoseconds.
fn waveform_period(o: &Obj) -> Result<u64, TdmsKind> {
    let timing = |what: String| TdmsKind::Timing {
        channel: o.name.clone(),
        what,
    };
    let Some(inc) = o.prop("wf_increment").and_then(Prop::num) else {
        return Err(TdmsKind::NoTiming {
            channel: o.name.clone(),
        });
    };
    let p = (inc * 1e9).round();
    if !(1.0..9e18).contains(&p) {
        return Err(timing(format!(
            "wf_increment {inc} s is not a sample period"
        )));
    }
    Ok(p as u64)
}

/// A channel of the file: `Group/Channel`, topic `/Group/Channel`, unit from `unit_string`
/// (else the name's suffix), sensor from `description`.
fn channel(o: &Obj) -> Channel {
    let name = o.name.clone();
    let bare = name.rsplit('/').next().unwrap_or("").to_string();
    let unit = o
        .prop("unit_string")
        .and_then(Prop::text)
        .map(str::trim)
        .filter(|u| !u.is_empty())
        .map(str::to_string)
        .or_else(|| unit_from_name(&bare).map(str::to_string))
        .unwrap_or_default();
    Channel {
        topic: format!("/{name}"),
        name,
        unit,
        sensor: o
            .prop("description")
            .and_then(Prop::text)
            .unwrap_or("")
            .to_string(),
    }
}

/// Each of the channels `timed`' first sample time relative to the earliest
/// (`wf_start_time + wf_start_offset`) into `start_ns`; the earliest (ns since 1904) when every
/// channel has a `wf_start_time`, else the offsets alone.
fn start_times(
    objects: &Objects,
    timed: &[&SegChan],
    start_ns: &mut [i64],
) -> Result<Option<i128>, TdmsKind> {
    let all = timed
        .iter()
        .all(|c| matches!(objects[c.obj].prop("wf_start_time"), Some(Prop::Time(..))));
    let mut abs = Vec::with_capacity(timed.len());
    for c in timed {
        let o = &objects[c.obj];
        let off_s = o.prop("wf_start_offset").and_then(Prop::num).unwrap_or(0.0);
        if off_s.is_nan() || off_s.abs() > 1e9 {
            return Err(TdmsKind::Timing {
                channel: o.name.clone(),
                what: format!("wf_start_offset {off_s} s is not a time offset"),
            });
        }
        let t = match o.prop("wf_start_time") {
            Some(Prop::Time(s, f)) if all => time_ns(*s, *f),
            _ => 0,
        };
        abs.push(t + (off_s * 1e9).round() as i128);
    }
    let origin = abs.iter().copied().min().unwrap_or(0);
    for (i, (s, a)) in start_ns.iter_mut().zip(&abs).enumerate() {
        let rel = a - origin;
        if rel > 1_000_000_000_000_000_000 {
            return Err(TdmsKind::Timing {
                channel: objects[timed[i].obj].name.clone(),
                what: format!(
                    "starts {} s after the first channel (wf_start_time)",
                    rel / 1_000_000_000
                ),
            });
        }
        *s = rel as i64;
    }
    Ok(all.then_some(origin))
}

/// The channels of the first segment with data must overlap in time: a start offset that puts
/// one channel after the end of another's first chunk, and more than [`MAX_START_LAG_S`] after
/// its start (a `wf_start_offset` of 1e8 s), would make a run of a hundred million seconds
/// without a strike. A shorter lag is read as the late channel's dropouts.
/// Move each channel's start onto the sample grid of the earliest one (the nearest sample), with
/// a note per channel moved: a start half a period off (a `wf_start_offset` of 0.5 ms at 1 kHz)
/// has no place on one grid, and the channels are aligned by sample.
fn onto_grid(
    objects: &Objects,
    timed: &[&SegChan],
    start_ns: &mut [i64],
    period_ns: u64,
) -> Vec<String> {
    let p = period_ns as i64;
    let mut notes = Vec::new();
    for (k, s) in start_ns.iter_mut().enumerate() {
        let off = s.rem_euclid(p);
        if off != 0 {
            let moved = if 2 * off >= p { p - off } else { -off };
            *s += moved;
            notes.push(format!(
                "channel `{}` starts {} ms off the sample grid of the others (wf_start_offset or wf_start_time): read from the nearest sample, {:+} ms",
                objects[timed[k].obj].name,
                off as f64 * 1e-6,
                moved as f64 * 1e-6
            ));
        }
    }
    notes
}

/// Longest lag between two channels' starts read as dropouts when they do not overlap, s.
pub const MAX_START_LAG_S: f64 = 60.0;

fn overlap(
    objects: &Objects,
    timed: &[&SegChan],
    start_ns: &[i64],
    period_ns: u64,
) -> Result<(), TdmsKind> {
    let end =
        |k: usize| start_ns[k].saturating_add((timed[k].n as i64).saturating_mul(period_ns as i64));
    let (Some(late), Some(early)) = (
        (0..timed.len()).max_by_key(|&k| start_ns[k]),
        (0..timed.len()).min_by_key(|&k| end(k)),
    ) else {
        return Ok(());
    };
    let lag_ns = start_ns[late] - start_ns[early];
    if start_ns[late] >= end(early) && lag_ns as f64 > MAX_START_LAG_S * 1e9 {
        return Err(TdmsKind::Timing {
            channel: objects[timed[late].obj].name.clone(),
            what: format!(
                "starts {} s after the start of `{}`, after its first {} samples end (wf_start_offset or wf_start_time): the channels do not overlap in time; export them with one start, or fix the offsets",
                lag_ns as f64 * 1e-9,
                objects[timed[early].obj].name,
                timed[early].n
            ),
        });
    }
    Ok(())
}

/// `wip inspect` lines: groups with their channels, units, types and scales.
fn describe_groups(channels: &[Channel], types: &[u32], scales: &[Vec<(f64, f64)>]) -> Vec<String> {
    let mut groups: Vec<(String, Vec<String>)> = Vec::new();
    for (i, ch) in channels.iter().enumerate() {
        let (g, c) = ch.name.split_once('/').unwrap_or(("", ch.name.as_str()));
        let mut s = format!(
            "{c} [{}] {}",
            if ch.unit.is_empty() { "?" } else { &ch.unit },
            type_name(types[i])
        );
        if !scales[i].is_empty() {
            let terms: Vec<String> = scales[i]
                .iter()
                .map(|(a, b)| format!("{a:?}·x + {b:?}"))
                .collect();
            s.push_str(&format!(" scaled {}", terms.join(" then ")));
        }
        match groups.iter_mut().find(|(name, _)| name == g) {
            Some((_, v)) => v.push(s),
            None => groups.push((g.to_string(), vec![s])),
        }
    }
    groups
        .into_iter()
        .map(|(g, v)| format!("TDMS group `{g}`: {}", v.join(", ")))
        .collect()
}

/// The linear scale chain of an object, `None` when it has no scaling or is stored scaled.
fn scaling(o: &Obj) -> Result<Option<Vec<(f64, f64)>>, String> {
    let scale_key = |i: usize, k: &str| format!("NI_Scale[{i}]_{k}");
    let count = match o.prop("NI_Number_Of_Scales").and_then(Prop::num) {
        Some(n) => n as usize,
        None => o
            .props
            .iter()
            .filter_map(|(k, _)| {
                k.strip_prefix("NI_Scale[")?
                    .strip_suffix("]_Scale_Type")?
                    .parse::<usize>()
                    .ok()
            })
            .max()
            .map_or(0, |m| m + 1),
    };
    if count == 0 {
        return Ok(None);
    }
    let status = o
        .prop("NI_Scaling_Status")
        .and_then(Prop::text)
        .unwrap_or("unscaled");
    if status.eq_ignore_ascii_case("scaled") {
        return Ok(None);
    }
    let mut chain = Vec::new();
    let mut i = count - 1;
    for _ in 0..=count {
        let kind = o
            .prop(&scale_key(i, "Scale_Type"))
            .and_then(Prop::text)
            .ok_or_else(|| format!("scale NI_Scale[{i}] has no type (a DAQmx scaler)"))?;
        if kind != "Linear" {
            return Err(format!(
                "scale NI_Scale[{i}] is `{kind}`; wip applies only Linear scales"
            ));
        }
        let get = |k: &str| {
            o.prop(&scale_key(i, k))
                .and_then(Prop::num)
                .ok_or_else(|| format!("linear scale NI_Scale[{i}] has no {k}"))
        };
        chain.push((get("Linear_Slope")?, get("Linear_Y_Intercept")?));
        match o
            .prop(&scale_key(i, "Linear_Input_Source"))
            .and_then(Prop::num)
        {
            None => {
                chain.reverse();
                return Ok(Some(chain));
            }
            Some(s) if s == INDEX_NONE as f64 => {
                chain.reverse();
                return Ok(Some(chain));
            }
            Some(s) if s >= 0.0 && (s as usize) < count => i = s as usize,
            Some(s) => return Err(format!("scale NI_Scale[{i}] has input source {s}")),
        }
    }
    Err("the scales form a cycle".to_string())
}
