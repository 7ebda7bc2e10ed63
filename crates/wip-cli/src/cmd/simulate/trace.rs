//! Sampled traces, shared by the single strike and `--strikes`: the flags that shape them
//! (`--rate`, `--wob-n`, `--channels`) and the writer that streams the model's samples into a
//! table (.parquet) or a telemetry file (.csv, .mcap).

use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::ValueEnum;
use wip_model::sensors::Instruments;
use wip_model::Sample;
use wip_telemetry::atomic::AtomicFile;
use wip_telemetry::{block_len, Block, Channel, Header, Sink as TelemetrySink};

use super::psig;
use crate::out::table::{Cell, Format as TableFormat, Kind, TableWriter};

/// Sample rate of written traces when neither `--rate` nor a scenario sets one.
pub(super) const DEFAULT_RATE_HZ: f64 = 50_000.0;

/// The rates `--rate` accepts, Hz: those the readers and the analysis take (an MCAP sample
/// period of 1 µs to 0.1 s, `wip_telemetry::mcap::PERIOD_RANGE_NS`), so that every file
/// `wip simulate` writes can be read back and analysed.
pub(super) const RATE_RANGE_HZ: (f64, f64) = wip_analyze::condition::RATE_RANGE_HZ;

/// Most samples one trace holds: 10^8, 33 min at 50 kHz or 28 h at 1 kHz (about 6 GB of MCAP or
/// 10 GB of CSV with every channel). A run that would write more is refused.
pub const MAX_TRACE_SAMPLES: u64 = 100_000_000;

/// `--rate`: a number of Hz within [`RATE_RANGE_HZ`].
fn parse_rate_hz(s: &str) -> Result<f64, String> {
    let rate: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}`: not a number of Hz"))?;
    let (lo, hi) = RATE_RANGE_HZ;
    if !(lo..=hi).contains(&rate) {
        return Err(format!(
            "`{s}`: the sample rate must be from {lo} Hz to {hi} Hz (what the readers and the analysis accept)"
        ));
    }
    Ok(rate)
}

/// How traces are sampled and which channels telemetry files carry. `--sweep` and
/// `--reproduce` write no trace and refuse these flags.
#[derive(Debug, clap::Args)]
#[command(next_help_heading = "Traces (single strike and --strikes)")]
pub(super) struct TraceArgs {
    /// Sample rate of written traces and telemetry, 10 to 1e6 Hz [default: 50000; 1000 with
    /// --scenario rock].
    #[arg(long, value_name = "HZ", value_parser = parse_rate_hz)]
    rate: Option<f64>,
    /// Weight on bit for the load-cell channel f_load_n = WOB - F_h, N (finite, >= 0).
    #[arg(long, default_value_t = 37.0, value_name = "N", value_parser = parse_wob_n)]
    pub(super) wob_n: f64,
    /// Channels of .csv/.mcap telemetry: all (default), or spec (what a rig logs).
    #[arg(long, value_enum, default_value = "all")]
    pub(super) channels: Channels,
}

/// `--wob-n`: a weight on bit in N, finite and not negative (the bit is pressed onto the rock).
fn parse_wob_n(s: &str) -> Result<f64, String> {
    let wob: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}`: not a number of N"))?;
    if !(wob.is_finite() && wob >= 0.0) {
        return Err(format!(
            "`{s}`: the weight on bit must be finite and >= 0 N"
        ));
    }
    Ok(wob)
}

impl TraceArgs {
    /// `--rate` (clap has checked its range), or `default_hz`.
    pub(super) fn rate_hz(&self, default_hz: f64) -> f64 {
        self.rate.unwrap_or(default_hz)
    }
}

/// Which channels telemetry files carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(super) enum Channels {
    /// Every column, model-only ones included.
    All,
    /// Only the channels a rig logs: t_s, p_vent_psig, p_hammer_psig, f_load_n.
    Spec,
}

const TRACE_SCHEMA: [(&str, Kind); 9] = [
    ("t_s", Kind::F64),
    ("p_vent_psig", Kind::F64),
    ("p_hammer_psig", Kind::F64),
    ("f_load_n", Kind::F64),
    ("y_m", Kind::F64),
    ("ydot_mps", Kind::F64),
    ("p_exhaust_psig", Kind::F64),
    ("t_h_k", Kind::F64),
    ("a_v1_m2", Kind::F64),
];

fn trace_row(s: &Sample, p_atm: f64, wob_n: f64) -> [Cell; 9] {
    [
        Cell::F(s.t_s),
        Cell::F(psig(s.p_v_pa, p_atm)),
        Cell::F(psig(s.p_h_pa, p_atm)),
        Cell::F(wob_n - s.f_h_n),
        Cell::F(s.y_m),
        Cell::F(s.ydot_m_s),
        Cell::F(psig(s.p_e_pa, p_atm)),
        Cell::F(s.t_h_k),
        Cell::F(s.a_v1_m2),
    ]
}

/// Writes samples into a table (.parquet) or a telemetry file (.csv, .mcap), keeping the first
/// error (the model's sink cannot fail). The file is written under a temporary name and renamed
/// into place by [`TraceSink::finish`]; stale temporary files of a killed run beside it are
/// removed first (only those whose process is gone).
pub(super) struct TraceSink {
    out: TraceOut,
    err: Option<anyhow::Error>,
    p_atm: f64,
    wob_n: f64,
    rows: u64,
    /// The most samples written ([`MAX_TRACE_SAMPLES`]).
    max_rows: u64,
    instruments: Option<Instruments>,
}

enum TraceOut {
    None,
    Table(TableWriter),
    Telemetry {
        sink: TelemetrySink,
        block: Block,
        period_ns: i64,
        next_n: i64,
        len: usize,
    },
}

/// How many trace columns after `t_s` a telemetry file carries.
pub(super) fn n_trace_channels(c: Channels) -> usize {
    match c {
        Channels::All => TRACE_UNITS.len(),
        Channels::Spec => 3,
    }
}

/// Units of the trace columns after `t_s`.
const TRACE_UNITS: [&str; 8] = ["psig", "psig", "N", "m", "m/s", "psig", "K", "m^2"];
const TRACE_SENSORS: [&str; 8] = [
    "model vent chamber pressure",
    "model hammer chamber pressure",
    "model load cell, WOB - F_h",
    "model hammer position",
    "model hammer velocity",
    "model exhaust chamber pressure",
    "model hammer chamber temperature",
    "model valve-1 open area",
];

impl TraceSink {
    /// A writer to `path` (or to nowhere) whose telemetry files carry the first `n_channels`
    /// trace columns after `t_s`; `instruments`, if given, read the pressures and the load.
    pub(super) fn new(
        path: Option<&PathBuf>,
        comments: &[String],
        p_atm: f64,
        wob_n: f64,
        rate_hz: f64,
        instruments: Option<Instruments>,
        n_channels: usize,
    ) -> Result<Self> {
        if let Some(p) = path {
            AtomicFile::remove_stale(p);
        }
        let out = match path {
            None => TraceOut::None,
            Some(p) if TableFormat::of(p).ok() == Some(TableFormat::Parquet) => {
                TraceOut::Table(TableWriter::create(p, &TRACE_SCHEMA, comments, &[])?)
            }
            Some(p) => {
                if wip_telemetry::Format::for_output(p).is_err() {
                    bail!(
                        "{}: unknown output format (use .csv, .mcap or .parquet)",
                        p.display()
                    );
                }
                let period = 1e9 / rate_hz;
                if (period - period.round()).abs() > 1e-6 {
                    bail!("--rate {rate_hz}: telemetry needs a sample period of whole nanoseconds");
                }
                let period_ns = period.round() as i64;
                let channels = TRACE_SCHEMA[1..]
                    .iter()
                    .take(n_channels)
                    .zip(TRACE_UNITS.iter().zip(TRACE_SENSORS))
                    .map(|((name, _), (unit, sensor))| {
                        let mut c = Channel::from_column(name);
                        c.unit = unit.to_string();
                        c.sensor = sensor.to_string();
                        c
                    })
                    .collect();
                let header = Header {
                    channels,
                    period_ns: period_ns as u64,
                    comments: comments.to_vec(),
                };
                let len = block_len(period_ns as u64);
                TraceOut::Telemetry {
                    sink: TelemetrySink::create(p, &header)?,
                    block: Block {
                        t0_ns: 0,
                        values: (0..n_channels).map(|_| Vec::with_capacity(len)).collect(),
                    },
                    period_ns,
                    next_n: 0,
                    len,
                }
            }
        };
        Ok(Self {
            out,
            err: None,
            p_atm,
            wob_n,
            rows: 0,
            max_rows: MAX_TRACE_SAMPLES,
            instruments,
        })
    }

    pub(super) fn push(&mut self, s: &Sample) {
        if self.err.is_some() {
            return;
        }
        if self.rows == self.max_rows && !matches!(self.out, TraceOut::None) {
            self.err = Some(anyhow::anyhow!(
                "the trace reached {} samples at t = {} s, the most one file holds: lower --rate \
                 or --strikes (nothing was written)",
                self.max_rows,
                s.t_s
            ));
            return;
        }
        let mut row = trace_row(s, self.p_atm, self.wob_n);
        if let (Some(ins), [_, Cell::F(pv), Cell::F(ph), Cell::F(fl), ..]) =
            (self.instruments.as_mut(), &mut row)
        {
            let r = ins.read(s.t_s, *pv, *ph, *fl);
            (*pv, *ph, *fl) = (r.p_vent_psig, r.p_hammer_psig, r.f_load_n);
        }
        let res = match &mut self.out {
            TraceOut::None => Ok(()),
            TraceOut::Table(t) => t.write_row(&row),
            TraceOut::Telemetry {
                sink,
                block,
                period_ns,
                next_n,
                len,
            } => {
                if block.is_empty() {
                    block.t0_ns = *next_n * *period_ns;
                }
                for (v, c) in block.values.iter_mut().zip(&row[1..]) {
                    if let Cell::F(x) = c {
                        v.push(*x);
                    }
                }
                *next_n += 1;
                if block.len() == *len {
                    let r = sink.write_block(block).map_err(anyhow::Error::from);
                    block.values.iter_mut().for_each(Vec::clear);
                    r
                } else {
                    Ok(())
                }
            }
        };
        self.rows += 1;
        if let Err(e) = res {
            self.err = Some(e);
        }
    }

    pub(super) fn finish(self) -> Result<u64> {
        if let Some(e) = self.err {
            return Err(e);
        }
        match self.out {
            TraceOut::None => {}
            TraceOut::Table(t) => t.finish()?,
            TraceOut::Telemetry {
                mut sink, block, ..
            } => {
                if !block.is_empty() {
                    sink.write_block(&block)?;
                }
                sink.finish()?;
            }
        }
        Ok(self.rows)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t_s: f64) -> Sample {
        Sample {
            t_s,
            p_v_pa: 2e5,
            p_h_pa: 1.5e5,
            p_e_pa: 101_325.0,
            y_m: 0.01,
            ydot_m_s: 1.0,
            t_h_k: 300.0,
            f_h_n: 10.0,
            a_v1_m2: 1e-4,
        }
    }

    /// A trace that reaches its cap stops, fails with the time it got to, and leaves no file
    /// (neither the target nor a temporary one).
    #[test]
    fn a_trace_over_its_cap_fails_and_writes_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.csv");
        let mut sink = TraceSink::new(Some(&path), &[], 101_325.0, 37.0, 1000.0, None, 3).unwrap();
        sink.max_rows = 5;
        for k in 0..8 {
            sink.push(&sample(k as f64 * 1e-3));
        }
        assert_eq!(
            sink.finish().unwrap_err().to_string(),
            "the trace reached 5 samples at t = 0.005 s, the most one file holds: lower --rate or \
             --strikes (nothing was written)"
        );
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    #[test]
    fn rates_and_weights_on_bit() {
        assert_eq!(parse_rate_hz("10"), Ok(10.0));
        assert_eq!(parse_rate_hz("1e6"), Ok(1e6));
        for bad in ["1e9", "9.99", "0", "-5", "nan", "inf"] {
            assert_eq!(
                parse_rate_hz(bad).unwrap_err(),
                format!("`{bad}`: the sample rate must be from 10 Hz to 1000000 Hz (what the readers and the analysis accept)"),
            );
        }
        assert_eq!(
            parse_rate_hz("fast").unwrap_err(),
            "`fast`: not a number of Hz"
        );
        // The readers' range: an MCAP sample period of 1 µs to 0.1 s.
        let (lo_ns, hi_ns) = wip_telemetry::mcap::PERIOD_RANGE_NS;
        assert_eq!(RATE_RANGE_HZ, (1e9 / hi_ns as f64, 1e9 / lo_ns as f64));
        assert_eq!(parse_wob_n("0"), Ok(0.0));
        for bad in ["nan", "-1", "inf"] {
            assert_eq!(
                parse_wob_n(bad).unwrap_err(),
                format!("`{bad}`: the weight on bit must be finite and >= 0 N")
            );
        }
    }
}
