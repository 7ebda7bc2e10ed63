//! Telemetry in memory: channels, aligned multi-channel sample blocks, and what a reader saw.
//!
//! A file's channels share one sample clock (the DAQ samples every sensor at one rate):
//! a [`Block`] is a run of consecutive samples of every channel, `values[c][i]` the sample `i` of
//! channel `c` at `t0_ns + i * period_ns`, NaN for a dropout (`null` in MCAP, an empty cell in
//! CSV). Values stay in their file's unit ([`Channel::unit`]).

use std::collections::VecDeque;

use std::path::Path;

use crate::core::error::{AlignError, ChannelError, Result};

/// Samples per block: about 1000 samples or 50 ms, whichever is shorter (the `wip.telemetry`
/// profile's block size).
pub fn block_len(period_ns: u64) -> usize {
    let by_time = (50_000_000 / period_ns.max(1)) as usize;
    by_time.clamp(1, 1000)
}

/// The drill channel a column or topic carries, if any: vent pressure, hammer pressure, load-cell
/// force.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    Vent,
    Hammer,
    Load,
}

impl Role {
    pub const ALL: [Role; 3] = [Role::Vent, Role::Hammer, Role::Load];

    /// Default CSV column.
    pub fn column(self) -> &'static str {
        match self {
            Role::Vent => "p_vent_psig",
            Role::Hammer => "p_hammer_psig",
            Role::Load => "f_load_n",
        }
    }

    /// Default MCAP topic.
    pub fn topic(self) -> &'static str {
        match self {
            Role::Vent => "/wip/vent_pressure",
            Role::Hammer => "/wip/hammer_pressure",
            Role::Load => "/wip/load_force",
        }
    }

    pub fn of_column(name: &str) -> Option<Role> {
        Role::ALL.into_iter().find(|r| r.column() == name)
    }

    pub fn of_topic(topic: &str) -> Option<Role> {
        Role::ALL.into_iter().find(|r| r.topic() == topic)
    }
}

/// One channel of a file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Channel {
    /// CSV column name (kept in MCAP channel metadata `column`).
    pub name: String,
    /// MCAP topic.
    pub topic: String,
    /// Unit label as found (`psig`, `N`, ...; empty when unknown).
    pub unit: String,
    /// Free sensor description.
    pub sensor: String,
}

impl Channel {
    /// A channel known by its CSV column name: the standard topics for the standard columns, `/wip/<name>`
    /// otherwise; unit from a bracket at the name's end (`Vent Pressure (psi)`, `PV [kPa]`), else
    /// from its suffix (`p_vent_psig`).
    pub fn from_column(name: &str) -> Self {
        let topic =
            Role::of_column(name).map_or_else(|| format!("/wip/{name}"), |r| r.topic().to_string());
        Self {
            name: name.to_string(),
            topic,
            unit: crate::core::units::unit_in_name(name)
                .or_else(|| crate::core::units::unit_from_name(name).map(str::to_string))
                .unwrap_or_default(),
            sensor: String::new(),
        }
    }
}

/// Most channel names a missing-channel message lists.
pub const LISTED_CHANNELS: usize = 30;

/// The name a reader gives one of several channels of the same name (or topic): the name and
/// its place in the file, `p_vent_psig (column 4)`, `/wip/vent_pressure (channel id 3)`.
pub fn with_place(name: &str, place: &str) -> String {
    format!("{name} ({place})")
}

/// The name and place of a name made by [`with_place`] (`column N` or `channel id N`).
pub fn split_place(s: &str) -> Option<(&str, &str)> {
    let body = s.strip_suffix(')')?;
    let i = body.rfind(" (")?;
    let place = &body[i + 2..];
    let num = place
        .strip_prefix("column ")
        .or_else(|| place.strip_prefix("channel id "))?;
    (!num.is_empty() && num.bytes().all(|b| b.is_ascii_digit())).then_some((&s[..i], place))
}

/// What a file holds besides its samples.
#[derive(Debug, Clone, PartialEq)]
pub struct Header {
    pub channels: Vec<Channel>,
    pub period_ns: u64,
    /// Free-text metadata lines (CSV `#` comments, MCAP metadata `wip.comments`).
    pub comments: Vec<String>,
}

impl Header {
    pub fn rate_hz(&self) -> f64 {
        1e9 / self.period_ns as f64
    }

    /// Index of the channel carrying `role`: by its standard column name or topic, or by the name given
    /// in `mapping` (a column name or a topic). When nothing matches exactly, a channel's bare
    /// name (after the last `/`: `PV` for the TDMS channel `Pressures/PV`) is matched, then any of
    /// these case-insensitively (`P_Vent_Psig`), each only when one channel matches. A clear error
    /// names what was looked for and what the file has.
    ///
    /// A name or topic the file has several times (the readers name each by its place,
    /// [`with_place`]) is refused, naming the places, unless `mapping` names one of them exactly
    /// (`p_vent_psig (column 4)`, or a column name of an MCAP channel whose topic is duplicated).
    pub fn role_index(&self, role: Role, mapping: Option<&str>) -> Result<usize, ChannelError> {
        let (name, topic) = match mapping {
            Some(m) => (m, m),
            None => (role.column(), role.topic()),
        };
        let bare = |c: &Channel| c.name.rsplit('/').next().unwrap_or("").to_string();
        let exact = self
            .channels
            .iter()
            .position(|c| c.name == name || c.topic == topic);
        let base_is = |s: &str, want: &str| split_place(s).is_some_and(|(b, _)| b == want);
        let dups: Vec<&Channel> = self
            .channels
            .iter()
            .filter(|c| base_is(&c.name, name) || base_is(&c.topic, topic))
            .collect();
        if !dups.is_empty() && (mapping.is_none() || exact.is_none()) {
            let place = |c: &Channel| {
                split_place(&c.name)
                    .or_else(|| split_place(&c.topic))
                    .map_or("?", |(_, p)| p)
                    .to_string()
            };
            return Err(ChannelError::Duplicate {
                role: role.label(),
                wanted: Self::wanted(role, mapping),
                places: dups.iter().map(|c| place(c)).collect::<Vec<_>>().join(", "),
                names: dups
                    .iter()
                    .map(|c| format!("`{}`", c.name))
                    .collect::<Vec<_>>()
                    .join(", "),
            });
        }
        if let Some(i) = exact {
            return Ok(i);
        }
        let tiers: [&dyn Fn(&Channel) -> bool; 2] = [&|c| bare(c) == name, &|c| {
            c.name.eq_ignore_ascii_case(name)
                || bare(c).eq_ignore_ascii_case(name)
                || c.topic.eq_ignore_ascii_case(topic)
        }];
        for matches in tiers {
            let found: Vec<usize> = (0..self.channels.len())
                .filter(|&i| matches(&self.channels[i]))
                .collect();
            match found.len() {
                0 => continue,
                1 => return Ok(found[0]),
                _ => {
                    return Err(ChannelError::Ambiguous {
                        role: role.label(),
                        wanted: name.to_string(),
                        matches: found
                            .iter()
                            .map(|&i| self.channels[i].name.as_str())
                            .collect::<Vec<_>>()
                            .join(", "),
                    })
                }
            }
        }
        let have: Vec<&str> = self.channels.iter().map(|c| c.name.as_str()).collect();
        let close =
            closest(name, &have).map_or(String::new(), |c| format!("; did you mean `{c}`?"));
        // A wide file's list is cut: the message names what there is, not every channel.
        let mut listed = have
            .iter()
            .take(LISTED_CHANNELS)
            .copied()
            .collect::<Vec<_>>()
            .join(", ");
        if have.len() > LISTED_CHANNELS {
            listed.push_str(&format!(", … {} more", have.len() - LISTED_CHANNELS));
        }
        Err(ChannelError::Missing {
            role: role.label(),
            wanted: Self::wanted(role, mapping),
            have: listed,
            hint: format!(
                "{close} (a channel's name goes in `--{key} NAME`, or `{key} = \"NAME\"` under a manifest run's [run.channels])",
                key = role.key()
            ),
        })
    }

    /// What [`Header::role_index`] looks for, as its messages say it.
    fn wanted(role: Role, mapping: Option<&str>) -> String {
        mapping.map_or_else(
            || format!("column `{}` or topic `{}`", role.column(), role.topic()),
            |m| format!("`{m}`"),
        )
    }
}

/// The name of `names` closest to `wanted` (case-insensitive edit distance), when it is close:
/// at most 2 edits, or a quarter of the name's length.
fn closest<'a>(wanted: &str, names: &[&'a str]) -> Option<&'a str> {
    let w: Vec<char> = wanted.to_lowercase().chars().collect();
    let distance = |n: &str| {
        let n: Vec<char> = n.to_lowercase().chars().collect();
        let mut row: Vec<usize> = (0..=n.len()).collect();
        for (i, a) in w.iter().enumerate() {
            let mut prev = row[0];
            row[0] = i + 1;
            for (j, b) in n.iter().enumerate() {
                let here = row[j + 1];
                row[j + 1] = (prev + usize::from(a != b)).min(row[j] + 1).min(here + 1);
                prev = here;
            }
        }
        row[n.len()]
    };
    let limit = (w.len() / 4).max(2);
    names
        .iter()
        .map(|n| (distance(n), *n))
        .filter(|(d, _)| *d > 0 && *d <= limit)
        .min_by_key(|(d, _)| *d)
        .map(|(_, n)| n)
}

impl Role {
    /// The role's key in the channel options and the manifest (`vent`, `hammer`, `load`).
    pub fn key(self) -> &'static str {
        match self {
            Role::Vent => "vent",
            Role::Hammer => "hammer",
            Role::Load => "load",
        }
    }

    pub fn label(self) -> &'static str {
        match self {
            Role::Vent => "vent-pressure",
            Role::Hammer => "hammer-pressure",
            Role::Load => "load-cell",
        }
    }
}

/// Consecutive samples of every channel (of the kept ones, after [`BlockSource::select`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Block {
    pub t0_ns: i64,
    pub values: Vec<Vec<f64>>,
}

impl Block {
    pub fn len(&self) -> usize {
        self.values.first().map_or(0, Vec::len)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A stretch of time with no samples between two blocks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gap {
    /// Time of the last sample before the gap.
    pub after_s: f64,
    /// Length of the gap beyond one sample period.
    pub missing_s: f64,
}

/// How far a row's time may be from its place on the sample grid, as a fraction of the period
/// (CSV, LVM). Within it the row is placed on the grid; beyond it the grid restarts at the row.
pub const GRID_TOLERANCE: f64 = 0.25;

/// A row whose time was more than [`GRID_TOLERANCE`] off its place on the sample grid: the
/// grid restarted at it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Resync {
    /// File line of the row.
    pub line: u64,
    pub t_s: f64,
    /// Row time minus its place on the grid.
    pub offset_s: f64,
    /// The file's sample period.
    pub period_ns: u64,
}

/// What a reader saw on the way: counts, gaps, dropouts, lost MCAP blocks, timing and
/// anything else worth a warning.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReadReport {
    pub samples: u64,
    /// Blocks delivered: as many as the block length cuts (the profile's, or the one the
    /// reader was given: [`BlockSource::set_block_len`]).
    pub blocks: u64,
    pub dropouts: u64,
    pub gaps: Vec<Gap>,
    /// MCAP messages missing by their per-channel sequence numbers.
    pub lost_blocks: u64,
    /// Largest distance of a row's time from its place on the sample grid, s (CSV, LVM): how
    /// far placing the samples on the grid moved them.
    pub max_grid_offset_s: f64,
    /// Rows more than [`GRID_TOLERANCE`] off the grid (the grid restarted at each), and the
    /// first of them.
    pub resyncs: u64,
    pub first_resync: Option<Resync>,
    /// What else the reader noticed, one line each: text columns read as nothing, duplicated
    /// channel names, a channel that fell silent, a chunk index that was not trusted.
    pub notes: Vec<String>,
}

impl ReadReport {
    /// What a user should know about the read besides the counts, one line each (without the
    /// file name): the notes, then the timing.
    pub fn warnings(&self) -> Vec<String> {
        let mut w = self.notes.clone();
        if let Some(r) = self.first_resync {
            w.push(format!(
                "the time column drifts off the sample grid (period {} ns): rows more than {} % of a period off their place, where the grid restarts: {} (the first at line {}, t = {} s, {} s off)",
                r.period_ns,
                GRID_TOLERANCE * 100.0,
                self.resyncs,
                r.line,
                r.t_s,
                r.offset_s
            ));
        }
        w
    }
}

/// A source of aligned blocks.
pub trait BlockSource {
    fn header(&self) -> &Header;
    /// The next block; `Ok(None)` at the end. After an error the source yields nothing more.
    fn next_block(&mut self) -> Result<Option<Block>>;
    /// The file being read.
    fn path(&self) -> &Path;
    fn report(&self) -> &ReadReport;
    /// Bytes of the file consumed so far (for progress; approximate).
    fn bytes_read(&self) -> u64 {
        0
    }
    /// Format-specific lines for `wip inspect`: a CSV's dialect, a TDMS file's groups, channels,
    /// rates and segment count, an LVM file's segments; then the read's warnings
    /// ([`ReadReport::warnings`]). Complete once the file is read to its end (segment counts
    /// and warnings grow while reading).
    fn describe(&self) -> Vec<String> {
        Vec::new()
    }
    /// Deliver only the channels `c` with `keep[c]` (a missing entry is `false`); called once,
    /// before the first block: a block's `values` then hold the kept channels in header order, and the header
    /// still lists every channel. A reader that can leave the other channels undecoded does so
    /// and returns `true`; one that cannot returns `false` and goes on delivering every channel
    /// ([`crate::select`] then drops them). The read itself (times, gaps, block lengths) is that of
    /// the whole file, but what the reader finds only by decoding an unkept channel's values (a
    /// bad cell, a bad message) is not found, and the [`ReadReport`]'s dropouts and notes cover
    /// the kept channels. A selection that keeps no channel is ignored.
    fn select(&mut self, _keep: &[bool]) -> bool {
        false
    }
    /// Decode ahead on `threads` worker threads of the reader's own (`1`: on the caller's
    /// thread, the default); the caller's thread puts their work in order. Called before the
    /// first block; a reader that has nothing to decode in parallel ignores it. The blocks, the
    /// report and every error are the same for any number.
    fn set_decode_threads(&mut self, _threads: usize) {}
    /// Cut blocks of up to `samples` samples (at least 1) instead of the `wip.telemetry`
    /// profile's [`block_len`], where the reader cuts rows or whole channels into blocks (CSV,
    /// LVM, TDMS). The MCAP reader ignores it and keeps the profile's length: its aligner turns
    /// a hole that every channel shares into a gap or into dropouts depending on how much it
    /// cuts at once. Called before the first block. A block still ends at every gap and grid
    /// restart: the samples, their times, the report (but for its count of blocks) and every
    /// error are the same for any length. Batch analysis asks for long blocks: fewer hand-offs
    /// per sample at low rates.
    fn set_block_len(&mut self, _samples: usize) {}
}

/// `src` delivering only the channels `c` with `keep[c]` ([`BlockSource::select`]): natively
/// where the reader can skip the others (CSV cells, MCAP messages are then not decoded), else by
/// dropping them from each block (TDMS, LVM).
pub fn select(mut src: Box<dyn BlockSource>, keep: &[bool]) -> Box<dyn BlockSource> {
    let n = src.header().channels.len();
    let keep: Vec<bool> = (0..n).map(|c| keep.get(c) == Some(&true)).collect();
    if keep.iter().all(|&k| k) || !keep.contains(&true) || src.select(&keep) {
        return src;
    }
    Box::new(Dropping { src, keep })
}

/// A source whose blocks lose the channels not kept.
struct Dropping {
    src: Box<dyn BlockSource>,
    keep: Vec<bool>,
}

impl BlockSource for Dropping {
    fn header(&self) -> &Header {
        self.src.header()
    }

    fn next_block(&mut self) -> Result<Option<Block>> {
        Ok(self.src.next_block()?.map(|b| Block {
            t0_ns: b.t0_ns,
            values: b
                .values
                .into_iter()
                .zip(&self.keep)
                .filter_map(|(v, &k)| k.then_some(v))
                .collect(),
        }))
    }

    fn path(&self) -> &Path {
        self.src.path()
    }

    fn report(&self) -> &ReadReport {
        self.src.report()
    }

    fn bytes_read(&self) -> u64 {
        self.src.bytes_read()
    }

    fn describe(&self) -> Vec<String> {
        self.src.describe()
    }

    fn set_decode_threads(&mut self, threads: usize) {
        self.src.set_decode_threads(threads);
    }

    fn set_block_len(&mut self, samples: usize) {
        self.src.set_block_len(samples);
    }
}

/// Merges per-channel runs of samples (MCAP messages) into aligned blocks on a common sample
/// index. Each channel keeps its pending runs with their start index; a block is cut only where
/// every channel's next data is known, so a gap shared by all channels is a gap (reported, not
/// filled) while samples missing from one channel are dropouts (NaN). Look-back is bounded by
/// the skew between channels (a file's messages are in time order).
///
/// With a wait bound ([`Aligner::set_max_wait`]), a channel whose data ends more than that many
/// samples before the latest run pushed (of any channel) is silent: the others are not held
/// back for it, its samples there are dropouts, and data of it that comes later for samples
/// already emitted is dropped (counted in [`Aligner::late_samples`]). Memory then stays within
/// the bound whatever a channel does.
///
/// A channel can be aligned by its sample counts alone ([`Aligner::push_count`]): it shapes the
/// blocks as if its values were there (gaps, lengths, silence), and the blocks leave it out.
pub struct Aligner {
    period_ns: u64,
    t_origin_ns: Option<i64>,
    /// Per channel: pending runs, in order.
    runs: Vec<VecDeque<Run>>,
    /// Per channel: aligned by its sample counts only, left out of the blocks.
    counted: Vec<bool>,
    /// Index after each channel's last pushed sample.
    ends: Vec<Option<i64>>,
    /// Next sample index to emit.
    emit: i64,
    /// Time just after the last emitted sample.
    end_ns: Option<i64>,
    /// Start index of the latest run pushed.
    now: i64,
    max_wait: Option<i64>,
    /// Per channel: filled with dropouts for want of data (reset when it delivers again).
    silent: Vec<bool>,
    /// Channels that fell silent, with the time of their first missing sample, ns; taken by
    /// the reader to report them.
    pub silenced: Vec<(usize, i64)>,
    /// Samples that came after their place was emitted, dropped.
    pub late_samples: u64,
    /// Samples pending, all channels.
    buffered: usize,
    pub report: ReadReport,
}

/// A channel's pending run of samples: its start index, length and values (none for a counted
/// channel).
#[derive(Clone)]
struct Run {
    start: i64,
    len: usize,
    values: Vec<f64>,
}

impl Run {
    /// Index after its last sample.
    fn end(&self) -> i64 {
        self.start + self.len as i64
    }
}

impl Aligner {
    pub fn new(n_channels: usize, period_ns: u64) -> Self {
        Self {
            period_ns,
            t_origin_ns: None,
            runs: vec![VecDeque::new(); n_channels],
            counted: vec![false; n_channels],
            ends: vec![None; n_channels],
            emit: 0,
            end_ns: None,
            now: i64::MIN,
            max_wait: None,
            silent: vec![false; n_channels],
            silenced: Vec::new(),
            late_samples: 0,
            buffered: 0,
            report: ReadReport::default(),
        }
    }

    /// Wait at most `samples` past a channel's last data for it (see the type's description).
    pub fn set_max_wait(&mut self, samples: u64) {
        self.max_wait = Some(samples.min(i64::MAX as u64) as i64);
    }

    /// Samples pending in all channels.
    pub fn buffered(&self) -> usize {
        self.buffered
    }

    /// Add a run of samples of channel `c` starting at `t0_ns`.
    pub fn push(&mut self, c: usize, t0_ns: i64, values: &[f64]) -> Result<(), AlignError> {
        self.push_run(c, t0_ns, values.len(), Some(values))
    }

    /// Add a run of `len` samples of channel `c` starting at `t0_ns`, by its length only: from
    /// then on the channel is left out of the blocks (its values are not known), and its
    /// dropouts are not counted. The blocks' times and lengths are those [`Aligner::push`] of
    /// the values would give.
    pub fn push_count(&mut self, c: usize, t0_ns: i64, len: usize) -> Result<(), AlignError> {
        self.counted[c] = true;
        self.push_run(c, t0_ns, len, None)
    }

    fn push_run(
        &mut self,
        c: usize,
        t0_ns: i64,
        len: usize,
        values: Option<&[f64]>,
    ) -> Result<(), AlignError> {
        let p = self.period_ns as i64;
        // After a gap that is not a whole number of periods (CSV files can have them), the
        // grid restarts at the first block past the gap, once everything before it is out.
        if let (Some(origin), Some(end)) = (self.t_origin_ns, self.end_ns) {
            let off_grid = (t0_ns - origin).rem_euclid(p) != 0;
            if off_grid && t0_ns > end && self.runs.iter().all(VecDeque::is_empty) {
                self.report.gaps.push(Gap {
                    after_s: (end - p) as f64 * 1e-9,
                    missing_s: (t0_ns - end) as f64 * 1e-9,
                });
                self.t_origin_ns = Some(t0_ns);
                self.emit = 0;
                self.now = i64::MIN;
                self.ends.iter_mut().for_each(|e| *e = None);
            }
        }
        let origin = *self.t_origin_ns.get_or_insert(t0_ns);
        let rel = t0_ns.saturating_sub(origin);
        if rel.rem_euclid(p) != 0 {
            return Err(AlignError::OffGrid {
                t0_ns,
                period_ns: p,
                origin_ns: origin,
            });
        }
        let idx = rel.div_euclid(p);
        if self.ends[c].is_some_and(|e| idx < e) {
            return Err(AlignError::Overlap { t0_ns });
        }
        // Samples before the emit point are already out (a channel that starts early, or one
        // that was silent and delivers late).
        let skip = (self.emit - idx).clamp(0, len as i64) as usize;
        self.late_samples += skip as u64;
        self.ends[c] = Some(idx + len as i64);
        self.now = self.now.max(idx);
        if skip < len {
            let values = match values {
                Some(v) => {
                    let kept = &v[skip..];
                    self.report.dropouts += kept.iter().filter(|x| x.is_nan()).count() as u64;
                    kept.to_vec()
                }
                None => Vec::new(),
            };
            self.buffered += len - skip;
            self.silent[c] = false;
            self.runs[c].push_back(Run {
                start: idx + skip as i64,
                len: len - skip,
                values,
            });
        }
        Ok(())
    }

    /// The index up to which a silent channel is filled with dropouts, if the wait bound
    /// allows any.
    fn fill_limit(&self) -> Option<i64> {
        let w = self.max_wait?;
        let limit = self.now.checked_sub(w)?;
        (limit > self.emit).then_some(limit)
    }

    /// Samples every channel has accounted for from the emit point (what `pop` without
    /// `flush` can emit).
    pub fn ready(&self) -> usize {
        if self.runs.iter().any(VecDeque::is_empty) {
            return 0;
        }
        let min_start = self
            .runs
            .iter()
            .filter_map(|q| q.front().map(|r| r.start))
            .min();
        let emit = min_start.map_or(self.emit, |s| s.max(self.emit));
        self.runs
            .iter()
            .map(|q| q.back().map_or(0, |r| r.end() - emit))
            .min()
            .unwrap_or(0)
            .max(0) as usize
    }

    /// Emit the longest stretch every channel has accounted for, at most `max_len` samples.
    /// With `flush` (end of file), channels that ended early are filled with NaN: the file's
    /// complete prefix. The block holds the channels not counted ([`Aligner::push_count`]), in
    /// order.
    pub fn pop(&mut self, max_len: usize, flush: bool) -> Option<Block> {
        let origin = self.t_origin_ns?;
        if self.runs.iter().all(VecDeque::is_empty) {
            return None;
        }
        let fill = if flush { None } else { self.fill_limit() };
        if !flush && fill.is_none() && self.runs.iter().any(VecDeque::is_empty) {
            return None; // a channel's next data is not known yet
        }
        let next_start = |q: &VecDeque<Run>| q.front().map(|r| r.start);
        let min_start = self.runs.iter().filter_map(next_start).min()?;
        if min_start > self.emit {
            // Every channel resumes later: a gap.
            if self.report.samples > 0 {
                let p = self.period_ns as i64;
                self.report.gaps.push(Gap {
                    after_s: ((self.emit - 1) * p + origin) as f64 * 1e-9,
                    missing_s: ((min_start - self.emit) * p) as f64 * 1e-9,
                });
            }
            self.emit = min_start;
        }
        // How far each channel is accounted for from the emit point: to the end of its last
        // pending run (holes before or between runs are known holes).
        let emit = self.emit;
        let reach: Vec<Option<i64>> = self
            .runs
            .iter()
            .map(|q| q.back().map(|r| r.end() - emit))
            .collect();
        let waited = fill.map_or(0, |l| l - emit);
        let n = if flush {
            reach.iter().flatten().copied().max()
        } else {
            reach.iter().map(|r| r.unwrap_or(0).max(waited)).min()
        }?
        .min(max_len as i64);
        if n <= 0 {
            return None;
        }
        if !flush {
            for (c, r) in reach.iter().enumerate() {
                if r.unwrap_or(0) < n && !self.silent[c] {
                    self.silent[c] = true;
                    let first = emit + r.unwrap_or(0).max(0);
                    self.silenced
                        .push((c, origin + first * self.period_ns as i64));
                }
            }
        }
        let mut values = Vec::with_capacity(self.runs.len());
        for (q, &counted) in self.runs.iter_mut().zip(&self.counted) {
            // A counted channel's runs are consumed the same way, without values.
            let mut v = Vec::with_capacity(if counted { 0 } else { n as usize });
            let mut got = 0i64;
            while got < n {
                let at = emit + got;
                match q.front_mut() {
                    Some(run) if run.start <= at => {
                        let off = (at - run.start) as usize;
                        let take = (run.len - off).min((n - got) as usize);
                        if !counted {
                            v.extend_from_slice(&run.values[off..off + take]);
                        }
                        got += take as i64;
                        self.buffered = self.buffered.saturating_sub(take);
                        if off + take == run.len {
                            q.pop_front();
                        }
                    }
                    Some(run) => {
                        let hole = (run.start - at).min(n - got) as usize;
                        got += hole as i64;
                        if !counted {
                            self.report.dropouts += hole as u64;
                            v.extend(std::iter::repeat_n(f64::NAN, hole));
                        }
                    }
                    None => {
                        let rest = (n - got) as usize;
                        got = n;
                        if !counted {
                            self.report.dropouts += rest as u64;
                            v.extend(std::iter::repeat_n(f64::NAN, rest));
                        }
                    }
                }
            }
            if !counted {
                values.push(v);
            }
        }
        let block = Block {
            t0_ns: origin + emit * self.period_ns as i64,
            values,
        };
        self.emit += n;
        self.end_ns = Some(origin + self.emit * self.period_ns as i64);
        self.report.samples += n as u64;
        self.report.blocks += 1;
        Some(block)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn role_lookup_and_missing_channel() {
        let h = Header {
            channels: vec![
                Channel::from_column("p_vent_psig"),
                Channel::from_column("ph"),
            ],
            period_ns: 1000,
            comments: vec![],
        };
        assert_eq!(h.role_index(Role::Vent, None).unwrap(), 0);
        assert_eq!(h.role_index(Role::Hammer, Some("ph")).unwrap(), 1);
        let e = h.role_index(Role::Hammer, None).unwrap_err().to_string();
        assert_eq!(e, "missing hammer-pressure channel: no column `p_hammer_psig` or topic `/wip/hammer_pressure` (the file has p_vent_psig, ph) (a channel's name goes in `--hammer NAME`, or `hammer = \"NAME\"` under a manifest run's [run.channels])");
        // A close name is suggested.
        let h = Header {
            channels: vec![
                Channel::from_column("p_vent_psig"),
                Channel::from_column("p_hamer_psig"),
            ],
            period_ns: 1000,
            comments: vec![],
        };
        let e = h.role_index(Role::Hammer, None).unwrap_err().to_string();
        assert!(e.contains("; did you mean `p_hamer_psig`?"), "{e}");
    }

    #[test]
    fn block_lengths() {
        assert_eq!(block_len(20_000), 1000, "50 kHz: 1000 samples = 20 ms");
        assert_eq!(block_len(1_000_000), 50, "1 kHz: 50 ms");
        assert_eq!(block_len(0), 1000);
    }

    #[test]
    fn aligns_channels_with_different_block_sizes() {
        let mut a = Aligner::new(2, 1000);
        a.push(0, 5000, &[1.0, 2.0, 3.0, 4.0]).unwrap();
        a.push(1, 5000, &[10.0, 20.0]).unwrap();
        let b = a.pop(100, false).unwrap();
        assert_eq!(b.t0_ns, 5000);
        assert_eq!(b.values, vec![vec![1.0, 2.0], vec![10.0, 20.0]]);
        assert!(
            a.pop(100, false).is_none(),
            "channel 1 has nothing more yet"
        );
        a.push(1, 7000, &[30.0, 40.0, 50.0]).unwrap();
        let b = a.pop(100, false).unwrap();
        assert_eq!(b.t0_ns, 7000);
        assert_eq!(b.values, vec![vec![3.0, 4.0], vec![30.0, 40.0]]);
        // At the end, the longer channel's tail comes out with NaN for the shorter one.
        let b = a.pop(100, true).unwrap();
        assert_eq!(b.values[1], vec![50.0]);
        assert!(b.values[0][0].is_nan());
        assert_eq!(a.report.samples, 5);
        assert_eq!(a.report.dropouts, 1);
    }

    #[test]
    fn lost_block_in_one_channel_is_dropouts_gap_in_all_is_a_gap() {
        let mut a = Aligner::new(2, 1000);
        a.push(0, 0, &[1.0, 2.0]).unwrap();
        a.push(1, 0, &[1.0, 2.0]).unwrap();
        assert_eq!(a.pop(10, false).unwrap().len(), 2);
        // Channel 0 loses samples 2..4, channel 1 does not.
        a.push(0, 4000, &[5.0]).unwrap();
        a.push(1, 2000, &[3.0, 4.0, 5.0]).unwrap();
        let b = a.pop(10, false).unwrap();
        assert_eq!(b.values[1], vec![3.0, 4.0, 5.0]);
        assert!(b.values[0][0].is_nan() && b.values[0][1].is_nan() && b.values[0][2] == 5.0);
        assert!(a.report.gaps.is_empty());
        // Both resume at sample 16 after sample 4: an 11-sample gap, no NaN filling.
        a.push(0, 16_000, &[7.0]).unwrap();
        a.push(1, 16_000, &[7.0]).unwrap();
        let b = a.pop(10, false).unwrap();
        assert_eq!(b.t0_ns, 16_000);
        assert_eq!(a.report.gaps.len(), 1);
        assert!((a.report.gaps[0].missing_s - 11e-6).abs() < 1e-15);
        assert!(a.push(0, 16_500, &[1.0]).is_err(), "off the grid");
        assert!(a.push(0, 10_000, &[1.0]).is_err(), "back in time");
    }

    #[test]
    fn a_silent_channel_is_filled_after_the_wait() {
        let mut a = Aligner::new(2, 1000);
        a.set_max_wait(10);
        a.push(0, 0, &[1.0; 4]).unwrap();
        a.push(1, 0, &[2.0; 4]).unwrap();
        assert_eq!(a.pop(100, false).unwrap().len(), 4);
        // Channel 1 stops; channel 0 goes on in runs of 4.
        for k in 1..=5 {
            a.push(0, k * 4000, &[1.0; 4]).unwrap();
        }
        assert_eq!(a.buffered(), 20);
        // Latest run starts at sample 20: samples before 20 - 10 are no longer waited for.
        let b = a.pop(100, false).unwrap();
        assert_eq!((b.t0_ns, b.len()), (4000, 6));
        assert!(b.values[1].iter().all(|x| x.is_nan()));
        assert_eq!(a.silenced, vec![(1, 4000)]);
        assert!(a.pop(100, false).is_none(), "within the wait");
        assert_eq!(a.buffered(), 14);
        // Data of channel 1 for samples already out is dropped and counted.
        a.push(1, 4000, &[2.0; 8]).unwrap();
        assert_eq!(a.late_samples, 6);
        let b = a.pop(100, false).unwrap();
        assert_eq!(b.values[1], vec![2.0, 2.0]);
    }

    /// The same runs, channel 1 once with its values and once by its counts: the blocks have
    /// the same times and lengths and channel 0's values, through a lost run of channel 0, a
    /// gap of both, a silent channel 1 and the flush at the end.
    #[test]
    fn a_counted_channel_shapes_the_blocks_as_its_values_do() {
        let runs: Vec<(usize, i64, Vec<f64>)> = vec![
            (0, 0, vec![1.0, 2.0, 3.0]),
            (1, 0, vec![10.0, 20.0]),
            (1, 2000, vec![30.0, 40.0, 50.0]),
            // Channel 0 loses samples 3..6, channel 1 does not.
            (1, 5000, vec![60.0, f64::NAN]),
            (0, 6000, vec![7.0, 8.0]),
            // Both resume at sample 20.
            (0, 20_000, vec![9.0; 4]),
            (1, 20_000, vec![90.0; 2]),
            // Channel 1 falls silent while channel 0 goes on.
            (0, 24_000, vec![5.0; 8]),
            (0, 32_000, vec![6.0; 8]),
            (0, 40_000, vec![4.0; 3]),
        ];
        let blocks = |counted: bool| {
            let mut a = Aligner::new(2, 1000);
            a.set_max_wait(10);
            let mut out = Vec::new();
            for (c, t0, v) in &runs {
                if counted && *c == 1 {
                    a.push_count(1, *t0, v.len()).unwrap();
                } else {
                    a.push(*c, *t0, v).unwrap();
                }
                while let Some(b) = a.pop(4, false) {
                    out.push(b);
                }
            }
            while let Some(b) = a.pop(4, true) {
                out.push(b);
            }
            (out, a.report.gaps.clone(), a.silenced.clone())
        };
        let (full, gaps, silenced) = blocks(false);
        let (counted, counted_gaps, counted_silenced) = blocks(true);
        let shape: Vec<(i64, usize)> = full.iter().map(|b| (b.t0_ns, b.len())).collect();
        assert_eq!(
            shape,
            [
                (0, 2),
                (2000, 1),
                (3000, 4),
                (7000, 3),
                (20_000, 2),
                (22_000, 4),
                (26_000, 4),
                (30_000, 4),
                (34_000, 4),
                (38_000, 4),
                (42_000, 1)
            ]
        );
        assert_eq!(
            full[2].values[0][..3].iter().filter(|x| x.is_nan()).count(),
            3
        );
        assert_eq!(gaps.len(), 1);
        assert_eq!(silenced, vec![(1, 7000), (1, 22_000)]);
        assert_eq!((counted_gaps, counted_silenced), (gaps, silenced));
        assert_eq!(counted.len(), full.len());
        for (f, c) in full.iter().zip(&counted) {
            assert_eq!((c.t0_ns, c.len(), c.values.len()), (f.t0_ns, f.len(), 1));
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&c.values[0]), bits(&f.values[0]));
        }
    }

    /// A reader without a native selection delivers every channel; [`select`] drops the others.
    #[test]
    fn select_drops_the_channels_a_reader_cannot_skip() {
        struct Two {
            header: Header,
            report: ReadReport,
            sent: bool,
        }
        impl BlockSource for Two {
            fn header(&self) -> &Header {
                &self.header
            }
            fn next_block(&mut self) -> Result<Option<Block>> {
                let first = !std::mem::replace(&mut self.sent, true);
                Ok(first.then(|| Block {
                    t0_ns: 5,
                    values: vec![vec![1.0, 2.0], vec![3.0, 4.0], vec![5.0, 6.0]],
                }))
            }
            fn path(&self) -> &Path {
                Path::new("two.tdms")
            }
            fn report(&self) -> &ReadReport {
                &self.report
            }
        }
        let src = || {
            Box::new(Two {
                header: Header {
                    channels: ["a", "b", "c"].map(Channel::from_column).to_vec(),
                    period_ns: 1,
                    comments: vec![],
                },
                report: ReadReport::default(),
                sent: false,
            })
        };
        let mut s = select(src(), &[false, true, true]);
        assert_eq!(
            s.header().channels.len(),
            3,
            "the header keeps every channel"
        );
        let b = s.next_block().unwrap().unwrap();
        assert_eq!(
            (b.t0_ns, b.values),
            (5, vec![vec![3.0, 4.0], vec![5.0, 6.0]])
        );
        assert!(s.next_block().unwrap().is_none());
        let mut none = select(src(), &[]);
        assert_eq!(
            none.next_block().unwrap().unwrap().values.len(),
            3,
            "a selection of nothing is ignored"
        );
    }

    #[test]
    fn duplicated_names_carry_their_place() {
        assert_eq!(
            split_place("p_vent_psig (column 4)"),
            Some(("p_vent_psig", "column 4"))
        );
        assert_eq!(
            split_place(&with_place("/wip/x", "channel id 3")),
            Some(("/wip/x", "channel id 3"))
        );
        assert_eq!(split_place("Pressure (psig)"), None);
        assert_eq!(split_place("x (column )"), None);
    }
}
