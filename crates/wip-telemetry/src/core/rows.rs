//! The row machinery of the text formats (CSV, LVM): timed rows cut into blocks on the sample
//! grid, with the sample period estimated from the first rows.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};

use crate::core::block::{block_len, Block, Gap, ReadReport, Resync, GRID_TOLERANCE};
use crate::core::error::{ErrorKind, Position, Result, TelemetryError};

/// A data row: time (ns), values, file line.
pub(crate) type Row = (i64, Vec<f64>, u64);

/// Where [`RowBlocks`] takes its rows from: one at a time, or, from a reader that parsed ahead,
/// runs of them in columns.
pub(crate) trait RowSource {
    /// The next row (the first of the current run, if there is one).
    fn read_row(&mut self) -> Result<Option<Row>>;

    /// Rows parsed ahead, at least one not taken, if the reader has them ready now.
    fn run(&mut self) -> Option<&mut RowRun> {
        None
    }
}

impl<F: FnMut() -> Result<Option<Row>>> RowSource for F {
    fn read_row(&mut self) -> Result<Option<Row>> {
        self()
    }
}

/// Rows parsed ahead, in columns: row `i` has time `t_ns[i]`, values `cols[k][i]` and file line
/// `line0 + i`; rows before `pos` are taken.
#[derive(Debug, Default)]
pub(crate) struct RowRun {
    pub t_ns: Vec<i64>,
    pub cols: Vec<Vec<f64>>,
    pub line0: u64,
    pub pos: usize,
}

impl RowRun {
    pub fn len(&self) -> usize {
        self.t_ns.len()
    }

    pub fn remaining(&self) -> usize {
        self.len() - self.pos
    }

    /// The next row as the row-by-row reader gives it: (time ns, values, file line).
    pub fn take(&mut self) -> (i64, Vec<f64>, u64) {
        let i = self.pos;
        self.pos += 1;
        (
            self.t_ns[i],
            self.cols.iter().map(|c| c[i]).collect(),
            self.line0 + i as u64,
        )
    }
}

/// Rows read at the start of a file to find its sample period.
pub const PERIOD_ROWS: usize = 1000;

/// An estimated sample rate within this many parts per million of a whole number of hertz is
/// taken as that rate (the timestamps' rounding, not the DAQ clock, makes the difference).
pub const RATE_SNAP_PPM: f64 = 10.0;

/// A row whose offset from the sample grid grew by more than this fraction of a period per row
/// since the grid's last start marks a change of the sample rate (an error), not drift...
const RATE_CHANGE_PER_ROW: f64 = 0.01;
/// ... once the grid has held this many rows; sooner, a row off the grid is a single late or
/// early timestamp (the grid restarts at it) unless the grid restarted, off the same way, within
/// the last [`RATE_CHANGE_REPEAT_ROWS`] rows: a rate that changed makes the restarts repeat.
const RATE_CHANGE_MIN_ROWS: u64 = 8;
const RATE_CHANGE_REPEAT_ROWS: u64 = 50;

/// The sample period of rows at times `t_ns` (the first rows of a file), whole nanoseconds.
///
/// The intervals up to the first one that does not increase are used. Their median over the
/// first 16 fixes a band of ±25 %; the run of intervals in the band from the first one in it
/// gives the estimate: the median of `(t[i + h] - t[i]) / h` with `h` half the run, which a
/// jittered row or a few outliers do not move and in which the timestamps' rounding is divided
/// by `h`. A rate within [`RATE_SNAP_PPM`] of a whole number of hertz is snapped to it.
pub(crate) fn estimate_period_ns(t_ns: &[i64]) -> u64 {
    let d: Vec<i128> = t_ns
        .windows(2)
        .map(|w| w[1] as i128 - w[0] as i128)
        .take_while(|&x| x > 0)
        .collect();
    if d.is_empty() {
        return 1;
    }
    let mut head: Vec<i128> = d.iter().take(16).copied().collect();
    head.sort_unstable();
    let med = head[head.len() / 2];
    let in_band = |x: i128| 4 * x >= 3 * med && 4 * x <= 5 * med;
    let start = d.iter().position(|&x| in_band(x)).unwrap_or(0);
    let m = d[start..]
        .iter()
        .take_while(|&&x| in_band(x))
        .count()
        .max(1);
    let t = &t_ns[start..=start + m];
    let h = (m / 2).max(1);
    let mut est: Vec<f64> = (0..=m - h)
        .map(|i| (t[i + h] as i128 - t[i] as i128) as f64 / h as f64)
        .collect();
    est.sort_by(f64::total_cmp);
    let p = est[est.len() / 2];
    let rate = 1e9 / p;
    let r = rate.round();
    let p = if r >= 1.0 && (rate - r).abs() <= RATE_SNAP_PPM * 1e-6 * r {
        1e9 / r
    } else {
        p
    };
    (p.round() as u64).max(1)
}

/// How a row follows the previous one.
enum Follows {
    Next,
    AfterGap,
}

/// Cuts a stream of timed rows into blocks on the sample grid (shared by the CSV and LVM
/// readers). The period is fixed before the first block ([`estimate_period_ns`] over the first
/// [`PERIOD_ROWS`] rows, or given); a row within ±25 % of the period after the previous one
/// continues the block, a longer interval is a gap, a shorter one or a time that does not
/// increase is an error naming the line. Every continuing row is also checked against its place
/// on the grid: beyond [`GRID_TOLERANCE`] of a period the grid restarts at the row (reported in
/// [`ReadReport::resyncs`]), unless the offset grew fast enough to be a rate change (an error).
pub(crate) struct RowBlocks {
    path: PathBuf,
    pub(crate) period_ns: u64,
    /// The block length asked for ([`BlockSource::set_block_len`]); else the profile's.
    len_asked: Option<usize>,
    pub(crate) report: ReadReport,
    /// The row read ahead (the first of the next block).
    pub(crate) ahead: Option<Row>,
    /// Rows read at the start (to find the period), after `ahead`, and the error that ended
    /// that read.
    queue: VecDeque<Row>,
    queued_error: Option<TelemetryError>,
    /// Where the next block starts on the grid when it continues the previous one.
    grid_next: Option<i64>,
    /// Where the grid last started: time, file line, rows placed on it since.
    anchor: (i64, u64, u64),
    /// The file line of the last restart of the grid at a row off it, and whether that row was
    /// late.
    last_resync: Option<(u64, bool)>,
    /// An error found after samples that are still to be delivered.
    error: Option<TelemetryError>,
    done: bool,
}

impl RowBlocks {
    pub(crate) fn new(path: &Path) -> Self {
        Self {
            path: path.to_path_buf(),
            period_ns: 0,
            len_asked: None,
            report: ReadReport::default(),
            ahead: None,
            queue: VecDeque::new(),
            queued_error: None,
            grid_next: None,
            anchor: (0, 0, 0),
            last_resync: None,
            error: None,
            done: false,
        }
    }

    pub(crate) fn set_period(&mut self, period_ns: u64) {
        self.period_ns = period_ns;
    }

    /// Blocks of up to `samples` samples from the next one on ([`BlockSource::set_block_len`]).
    pub(crate) fn set_block_len(&mut self, samples: usize) {
        self.len_asked = Some(samples.max(1));
    }

    /// Samples per block: the length asked for, else the profile's for the period.
    fn block_len(&self) -> usize {
        self.len_asked.unwrap_or_else(|| block_len(self.period_ns))
    }

    /// Read the first rows (after `read`, rows already read) up to [`PERIOD_ROWS`] and fix the
    /// period from them. An error before two rows are read is returned; a later one comes after
    /// the rows before it.
    pub(crate) fn start(
        &mut self,
        read: Vec<Row>,
        mut read_row: impl FnMut() -> Result<Option<Row>>,
    ) -> Result<()> {
        let mut rows = VecDeque::from(read);
        while rows.len() < PERIOD_ROWS {
            match read_row() {
                Ok(Some(r)) => rows.push_back(r),
                Ok(None) => break,
                Err(e) if rows.len() >= 2 => {
                    self.queued_error = Some(e);
                    break;
                }
                Err(e) => return Err(e),
            }
        }
        let err = |at, kind| TelemetryError::new(&self.path, at, kind);
        match rows.len() {
            0 => return Err(err(Position::File, ErrorKind::HeaderOnly)),
            1 => return Err(err(Position::File, ErrorKind::OneSample)),
            _ => {}
        }
        if rows[1].0 <= rows[0].0 {
            return Err(err(
                Position::Line(rows[1].2),
                ErrorKind::TimeNotIncreasing {
                    t_s: rows[1].0 as f64 * 1e-9,
                },
            ));
        }
        let times: Vec<i64> = rows.iter().map(|r| r.0).collect();
        self.set_period(estimate_period_ns(&times));
        self.ahead = rows.pop_front();
        self.queue = rows;
        Ok(())
    }

    /// The rows read at the start and not yet in a block (`ahead` first).
    pub(crate) fn queued_rows_mut(&mut self) -> impl Iterator<Item = &mut Row> {
        self.ahead.iter_mut().chain(self.queue.iter_mut())
    }

    fn pull(&mut self, src: &mut impl RowSource) -> Result<Option<Row>> {
        if let Some(r) = self.queue.pop_front() {
            return Ok(Some(r));
        }
        if let Some(e) = self.queued_error.take() {
            return Err(e);
        }
        src.read_row()
    }

    /// Place the rows of `run` from its position on, as long as each is the next sample on
    /// the grid within the tolerance and the block has room: what the row-by-row loop of
    /// [`RowBlocks::next_block`] does with such a row, for many at once. The first row that is
    /// anything else is left for that loop.
    fn place_run(
        &mut self,
        run: &mut RowRun,
        values: &mut [Vec<f64>],
        t0: i64,
        n: &mut usize,
        last_t: &mut i64,
    ) {
        let p = self.period_ns as i64;
        let p128 = p as i128;
        let tolerance = GRID_TOLERANCE * p as f64;
        let start = run.pos;
        let end = run.len().min(start + self.block_len().saturating_sub(*n));
        let (mut i, mut prev, mut max_off) = (start, *last_t, 0u64);
        while i < end {
            let t = run.t_ns[i];
            let dt = t as i128 - prev as i128;
            if dt <= 0 || 4 * dt < 3 * p128 || 4 * dt > 5 * p128 {
                break;
            }
            let on_grid = t0.saturating_add(((*n + i - start) as i64).saturating_mul(p));
            let Ok(off) = u64::try_from((t as i128 - on_grid as i128).unsigned_abs()) else {
                break;
            };
            if off as f64 > tolerance {
                break;
            }
            max_off = max_off.max(off);
            prev = t;
            i += 1;
        }
        let k = i - start;
        if k == 0 {
            return;
        }
        for (v, c) in values.iter_mut().zip(&run.cols) {
            v.extend_from_slice(&c[start..i]);
        }
        run.pos = i;
        *n += k;
        *last_t = prev;
        self.anchor.2 += k as u64;
        // The largest offset in seconds is the seconds of the largest offset (both conversions
        // are monotone).
        self.report.max_grid_offset_s = self.report.max_grid_offset_s.max(max_off as f64 * 1e-9);
    }

    /// The next block, pulling rows from `src`. Everything read before an error is delivered
    /// first; the error comes with the next call.
    pub(crate) fn next_block(&mut self, src: &mut impl RowSource) -> Result<Option<Block>> {
        if let Some(e) = self.error.take() {
            self.done = true;
            return Err(e);
        }
        if self.done {
            return Ok(None);
        }
        let Some((t_first, first, first_line)) = self.ahead.take() else {
            self.done = true;
            return Ok(None);
        };
        let t0 = match self.grid_next.take() {
            Some(t) => t,
            None => {
                self.anchor = (t_first, first_line, 0);
                t_first
            }
        };
        let mut values: Vec<Vec<f64>> = first
            .iter()
            .map(|x| {
                let mut v = Vec::with_capacity(self.block_len());
                v.push(*x);
                v
            })
            .collect();
        let p = self.period_ns as i64;
        let mut n = 1usize;
        let mut last_t = t_first;
        loop {
            if self.queue.is_empty() && self.queued_error.is_none() {
                if let Some(run) = src.run() {
                    self.place_run(run, &mut values, t0, &mut n, &mut last_t);
                    if run.remaining() == 0 {
                        continue;
                    }
                }
            }
            let row = match self.pull(src) {
                Ok(Some(r)) => r,
                Ok(None) => break,
                Err(e) => {
                    self.error = Some(e);
                    break;
                }
            };
            match self.follows(last_t, &row) {
                Err(e) => {
                    self.error = Some(e);
                    break;
                }
                Ok(Follows::AfterGap) => {
                    self.report.gaps.push(Gap {
                        after_s: last_t as f64 * 1e-9,
                        missing_s: (row.0 as i128 - last_t as i128 - p as i128) as f64 * 1e-9,
                    });
                    self.ahead = Some(row);
                    break;
                }
                Ok(Follows::Next) => {
                    let on_grid = t0.saturating_add((n as i64).saturating_mul(p));
                    let off = row.0 as i128 - on_grid as i128;
                    self.anchor.2 += 1;
                    let off_abs = off.unsigned_abs() as f64;
                    if off_abs > GRID_TOLERANCE * p as f64 {
                        let (t_a, line_a, k) = self.anchor;
                        let repeated = self.last_resync.is_some_and(|(line, late)| {
                            late == (off > 0)
                                && row.2.saturating_sub(line) <= RATE_CHANGE_REPEAT_ROWS
                        });
                        let growing = k >= RATE_CHANGE_MIN_ROWS
                            && off_abs > RATE_CHANGE_PER_ROW * p as f64 * k as f64;
                        if growing || repeated {
                            self.error = Some(TelemetryError::new(
                                &self.path,
                                Position::Line(row.2),
                                ErrorKind::PeriodChange {
                                    period_s: p as f64 / 1e9,
                                    new_period_s: ((row.0 as i128 - t_a as i128) as f64 / k as f64)
                                        .round()
                                        / 1e9,
                                    since_line: line_a,
                                    offset_s: off as f64 / 1e9,
                                },
                            ));
                            break;
                        }
                        self.last_resync = Some((row.2, off > 0));
                        self.report.resyncs += 1;
                        self.report.first_resync.get_or_insert(Resync {
                            line: row.2,
                            t_s: row.0 as f64 / 1e9,
                            offset_s: off as f64 / 1e9,
                            period_ns: self.period_ns,
                        });
                        self.ahead = Some(row);
                        break;
                    }
                    self.report.max_grid_offset_s =
                        self.report.max_grid_offset_s.max(off_abs * 1e-9);
                    if n == self.block_len() {
                        self.grid_next = Some(on_grid);
                        self.ahead = Some(row);
                        break;
                    }
                    for (v, x) in values.iter_mut().zip(&row.1) {
                        v.push(*x);
                    }
                    n += 1;
                    last_t = row.0;
                }
            }
        }
        self.report.samples += n as u64;
        self.report.blocks += 1;
        self.report.dropouts += values.iter().flatten().filter(|x| x.is_nan()).count() as u64;
        Ok(Some(Block { t0_ns: t0, values }))
    }

    fn follows(&self, last_t: i64, row: &Row) -> Result<Follows> {
        let p = self.period_ns as i128;
        let dt = row.0 as i128 - last_t as i128;
        let err = |kind| TelemetryError::new(&self.path, Position::Line(row.2), kind);
        if dt <= 0 {
            return Err(err(ErrorKind::TimeGoesBack {
                t_s: row.0 as f64 * 1e-9,
                previous_s: last_t as f64 * 1e-9,
            }));
        }
        if 4 * dt < 3 * p {
            return Err(err(ErrorKind::ShortInterval {
                dt_s: dt as f64 * 1e-9,
                period_s: p as f64 * 1e-9,
            }));
        }
        Ok(if 4 * dt > 5 * p {
            Follows::AfterGap
        } else {
            Follows::Next
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn period_estimate_ignores_a_jittered_row_and_timestamp_rounding() {
        let mut t: Vec<i64> = (0..1000).map(|k| k * 1_000_000).collect();
        t[1] = 1_100_000;
        assert_eq!(estimate_period_ns(&t), 1_000_000, "one jittered row");
        // Epoch times in f64 seconds: steps of about 238 ns.
        let t: Vec<i64> = (0..1000)
            .map(|k| ((1.7e9 + k as f64 * 0.001) * 1e9).round() as i64)
            .collect();
        assert_eq!(estimate_period_ns(&t), 1_000_000, "snapped to 1000 Hz");
        // A real 50 ppm clock error is kept, not snapped.
        let t: Vec<i64> = (0..1000).map(|k| k * 1_000_050).collect();
        assert_eq!(estimate_period_ns(&t), 1_000_050);
        // Two rows: their interval; a rate change after row 3 does not move the estimate.
        assert_eq!(estimate_period_ns(&[0, 20_000]), 20_000);
        assert_eq!(estimate_period_ns(&[0, 1000, 2000, 2500, 3000]), 1000);
    }
}
