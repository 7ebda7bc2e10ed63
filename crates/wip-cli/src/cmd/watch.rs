//! `wip watch SOURCE`: strikes as they happen, at the rig.
//!
//! The same pipeline as `wip analyze` (conditioning, the streaming driver in its live form,
//! trailing-window normalisation) on a live source: CSV on standard input (`-`), or a CSV or
//! MCAP file that another process is still writing, followed like `tail -f`.
//!
//! * stdout: one row per strike, flushed as soon as its window is complete: the `strikes.csv`
//!   header and columns, or with `--json` one JSON object per line. An abnormal strike's
//!   `E|L_int` uses the mean `L_int` of the normal strikes seen so far (the final outputs use the
//!   whole run's, as `wip analyze` does).
//! * stderr: warnings as they happen (gaps, dropouts, a saturated gauge, the abnormal share over
//!   the last 60 s of log above `--warn-abnormal`, from 5 strikes on, and back below it by 5
//!   points); on a terminal, a status line updated in place.
//! * The end: end of input for `-`; for a file, Ctrl-C or `--idle` seconds without growth. Then,
//!   with `--out`, the five outputs of `wip analyze --norm window:…`, written atomically (a second
//!   Ctrl-C kills the process; the outputs are then the previous ones or none).
//! * Memory: bounded without `--out` (a strike is forgotten once printed). With `--out` every
//!   strike is kept for the final outputs, about 0.2 kB per strike plus 8 bytes per sample of an
//!   abnormal strike's 0.18 s window (1.4 kB at 1 kHz): 30 to 130 MB a day at 1 kHz and
//!   1.8 strikes/s, with no to half abnormal strikes.

use std::collections::VecDeque;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use wip_analyze::condition::{ConditionReport, Conditioner};
use wip_analyze::config::Norm;
use wip_analyze::driver::{drive, Driver, Exec, Pass};
use wip_analyze::file::{calibrate_source, calibrated};
use wip_analyze::record::{lint_bound_j, Class, StrikeRecord, Strikes};
use wip_analyze::run::{RunInfo, RunPartial};
use wip_analyze::shoot::Hammer;
use wip_analyze::strikes::{strike_row, STRIKE_COLUMNS};
use wip_telemetry::table::{Cell, CsvTableWriter};
use wip_telemetry::ReadReport;

use super::options::ChannelArgs;
use super::options::{parse_norm, print_diagnostics, settings_json, CalibrationArgs, Method};

/// Follow a live source and print each strike as it happens.
#[derive(Debug, clap::Args)]
#[command(after_help = AFTER_HELP)]
pub struct Args {
    /// `-` for CSV on standard input, or a CSV or MCAP file being written.
    source: String,
    #[command(flatten)]
    channels: ChannelArgs,
    /// One JSON object per strike and line, instead of CSV rows.
    #[arg(long)]
    json: bool,
    /// At the end, write the outputs of `wip analyze` (strike tables and summaries) here.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Normalisation of the vent derivatives: a trailing window (a live source has no whole log).
    #[arg(long, default_value = "window:30s", value_parser = parse_norm, value_name = "window:DUR")]
    norm: Norm,
    /// `paper` or `tracking`, as for `wip analyze --method`.
    #[arg(long, value_enum, default_value_t = Method::Tracking)]
    method: Method,
    /// Warn when the abnormal share of the strikes over the last 60 s of log exceeds this.
    #[arg(long, default_value_t = 0.3, value_name = "FRACTION")]
    warn_abnormal: f64,
    /// For a file: stop after this many seconds without growth.
    #[arg(long, default_value_t = 10.0, value_name = "SECONDS")]
    idle: f64,
    /// Run id in the outputs (default: the file's stem, `stdin` for `-`).
    #[arg(long, value_name = "ID")]
    run_id: Option<String>,
    #[command(flatten)]
    calibration: CalibrationArgs,
}

const AFTER_HELP: &str = "\
Examples:
  daq-bridge | wip watch - --out results
  wip watch rig/run.mcap --idle 30 --json
  wip watch rig/run.csv --vent PV --hammer PH --warn-abnormal 0.2

Exit code 0, or 1 if the source could not be read to its end (what was seen is still written
with --out), 2 for a usage error.";

/// Set when the CSV source ended within a line.
static CUT_LINE: AtomicBool = AtomicBool::new(false);

/// Truncations of the followed file seen by its reader.
static TRUNCATIONS: AtomicU64 = AtomicU64::new(0);

/// Set by the first Ctrl-C or SIGTERM, or when standard output closes: the source then ends,
/// and the outputs are written.
static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_stop(sig: libc::c_int) {
    STOP.store(true, Ordering::SeqCst);
    // A second one kills the process as usual.
    // SAFETY: `signal` is async-signal-safe; SIG_DFL is a valid disposition.
    unsafe {
        libc::signal(sig, libc::SIG_DFL);
    }
}

/// Ctrl-C (SIGINT) and SIGTERM stop the input instead of the process, and a closed standard
/// output (`| head`) is an error of the write (SIGPIPE ignored) that stops it the same way.
/// Installed without `SA_RESTART`, so that a read blocked on a pipe returns and the follower
/// sees the flag.
fn catch_stops() {
    #[cfg(unix)]
    // SAFETY: the handler only stores an atomic and resets the disposition, both
    // async-signal-safe; the sigaction struct is zeroed and then filled in; SIG_IGN is a valid
    // disposition.
    unsafe {
        let mut sa: libc::sigaction = std::mem::zeroed();
        sa.sa_sigaction = on_stop as *const () as libc::sighandler_t;
        libc::sigemptyset(&mut sa.sa_mask);
        sa.sa_flags = 0;
        libc::sigaction(libc::SIGINT, &sa, std::ptr::null_mut());
        libc::sigaction(libc::SIGTERM, &sa, std::ptr::null_mut());
        libc::signal(libc::SIGPIPE, libc::SIG_IGN);
    }
}

/// Whether `e` is a write to a standard output that has closed.
fn broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// A file that does not exist yet is waited for, as `tail -F` does: until it appears, Ctrl-C, or
/// `idle` without it (then opening it reports the error).
fn wait_for(source: &str, idle: Duration) {
    let path = std::path::Path::new(source);
    if source == "-" || path.exists() {
        return;
    }
    eprintln!(
        "wip watch: {source} does not exist yet: waiting for it (at most --idle {} s; Ctrl-C stops)",
        idle.as_secs_f64()
    );
    let start = Instant::now();
    while !path.exists() && !STOP.load(Ordering::SeqCst) && start.elapsed() < idle {
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn usage(msg: &str) -> Result<ExitCode> {
    eprintln!("wip watch: {msg}");
    eprintln!("Try `wip watch --help`.");
    Ok(ExitCode::from(2))
}

/// Strike rows on stdout, flushed one by one.
enum Rows {
    Csv(Box<CsvTableWriter<std::io::Stdout>>),
    Json(std::io::Stdout),
}

impl Rows {
    fn new(json: bool) -> Result<Self> {
        Ok(if json {
            Rows::Json(std::io::stdout())
        } else {
            let cols = STRIKE_COLUMNS.map(|c| c.0);
            Rows::Csv(Box::new(CsvTableWriter::new(
                std::io::stdout(),
                &cols,
                Path::new("<stdout>"),
            )?))
        })
    }

    fn write(&mut self, cells: &[Cell]) -> Result<()> {
        match self {
            Rows::Csv(t) => {
                t.write_row(cells)?;
                t.flush()?;
            }
            Rows::Json(out) => {
                let mut m = serde_json::Map::new();
                for ((name, _), c) in STRIKE_COLUMNS.iter().zip(cells) {
                    let v = match c {
                        Cell::F(x) | Cell::OptF(Some(x)) if x.is_finite() => serde_json::json!(x),
                        Cell::I(i) | Cell::OptI(Some(i)) => serde_json::json!(i),
                        Cell::S(s) | Cell::OptS(Some(s)) => serde_json::json!(s),
                        Cell::B(b) => serde_json::json!(b),
                        _ => serde_json::Value::Null,
                    };
                    m.insert(name.to_string(), v);
                }
                let mut lock = out.lock();
                writeln!(lock, "{}", serde_json::Value::Object(m))?;
                lock.flush()?;
            }
        }
        Ok(())
    }
}

/// What the operator sees on stderr: warnings as they happen and the status line.
struct Console {
    status: bool,
    last_draw: Option<Instant>,
    warn_abnormal: f64,
    alarm: bool,
    /// `(t0, abnormal)` of the strikes of the last 60 s of log.
    recent: VecDeque<(f64, bool)>,
    n: usize,
    n_abn: usize,
    last_e_p: Option<f64>,
    sum_pv: f64,
    seen: (usize, u64, bool, u64),
}

/// Longest `--idle`, s: a year.
const MAX_IDLE_S: f64 = 3.2e7;

/// Widest status line, characters: an 80-column terminal does not wrap it.
const STATUS_COLUMNS: usize = 79;

/// The window of the abnormal share, s of log.
const SHARE_WINDOW_S: f64 = 60.0;

/// Strikes the window must hold before its abnormal share is warned of (about 11 s of log at
/// the drill's 1.8 strikes/s): a share of three strikes is no trend.
const SHARE_MIN_STRIKES: usize = 20;

/// The abnormal share must fall this far below `--warn-abnormal` before the warning is called
/// off, so that a share hovering at the threshold does not flap.
const SHARE_HYSTERESIS: f64 = 0.05;

impl Console {
    fn new(warn_abnormal: f64) -> Self {
        Self {
            status: std::io::stderr().is_terminal(),
            last_draw: None,
            warn_abnormal,
            alarm: false,
            recent: VecDeque::new(),
            n: 0,
            n_abn: 0,
            last_e_p: None,
            sum_pv: 0.0,
            seen: (0, 0, false, 0),
        }
    }

    fn line(&mut self, text: &str) {
        if self.status {
            eprint!("\r\x1b[K");
        }
        eprintln!("{text}");
        self.last_draw = None;
    }

    /// New reader and conditioning events since the last call.
    fn events(&mut self, path: &Path, read: &ReadReport, cond: &ConditionReport) {
        let (gaps, dropouts, saturated, lost) = self.seen;
        for g in read.gaps.iter().skip(gaps) {
            let text = format!(
                "wip: warning: {}: gap after t = {:.3} s, {:.3} s missing",
                path.display(),
                g.after_s,
                g.missing_s
            );
            self.line(&text);
        }
        if read.dropouts > dropouts + 10 {
            let text = format!(
                "wip: warning: {}: {} dropouts so far",
                path.display(),
                read.dropouts
            );
            self.line(&text);
            self.seen.1 = read.dropouts;
        }
        if read.lost_blocks > lost {
            let text = format!(
                "wip: warning: {}: {} lost blocks so far",
                path.display(),
                read.lost_blocks
            );
            self.line(&text);
            self.seen.3 = read.lost_blocks;
        }
        if cond.saturated() && !saturated {
            let text = format!(
                "wip: warning: {}: the hammer pressure is flat at its maximum, {} psig: the gauge looks saturated",
                path.display(),
                cond.ph_max_psig
            );
            self.line(&text);
            self.seen.2 = true;
        }
        self.seen.0 = read.gaps.len();
    }

    fn strike(&mut self, r: &StrikeRecord) {
        let abnormal = r.class == Class::Abnormal;
        self.n += 1;
        self.n_abn += abnormal as usize;
        self.sum_pv += r.pv_t0_psig;
        self.last_e_p = r.e_p_j.or(r.e_lint_j);
        self.recent.push_back((r.t0_s, abnormal));
        while self
            .recent
            .front()
            .is_some_and(|(t, _)| *t < r.t0_s - SHARE_WINDOW_S)
        {
            self.recent.pop_front();
        }
        let share = self.share();
        if !self.alarm && share > self.warn_abnormal && self.recent.len() >= SHARE_MIN_STRIKES {
            self.alarm = true;
            let text = format!(
                "wip: warning: at t = {:.1} s, {:.1} % of the strikes of the last 60 s are abnormal (above {:.0} %): check the valve's control magnet",
                r.t0_s,
                100.0 * share,
                100.0 * self.warn_abnormal
            );
            self.line(&text);
        } else if self.alarm && share <= self.warn_abnormal - SHARE_HYSTERESIS {
            self.alarm = false;
            let text = format!(
                "wip: at t = {:.1} s, the abnormal share is back to {:.1} % (below {:.0} %)",
                r.t0_s,
                100.0 * share,
                100.0 * (self.warn_abnormal - SHARE_HYSTERESIS)
            );
            self.line(&text);
        }
    }

    fn share(&self) -> f64 {
        let n = self.recent.len();
        if n == 0 {
            return 0.0;
        }
        self.recent.iter().filter(|(_, a)| *a).count() as f64 / n as f64
    }

    /// Redraw the status line (at most 4 times a second).
    fn draw(&mut self, log_s: f64) {
        if !self.status
            || self
                .last_draw
                .is_some_and(|t| t.elapsed() < Duration::from_millis(250))
        {
            return;
        }
        self.last_draw = Some(Instant::now());
        eprint!("\r\x1b[K{}", self.status_text(log_s));
        let _ = std::io::stderr().flush();
    }

    /// The status line: the log time, the strikes and their rate, the last `E_p`, the abnormal
    /// share, and the mean `p_v(t0)` if the line stays within [`STATUS_COLUMNS`] (the means of
    /// the energies are in the summary printed at the end).
    fn status_text(&self, log_s: f64) -> String {
        let rate = if log_s > 0.0 {
            self.n as f64 / log_s
        } else {
            0.0
        };
        let f = |x: Option<f64>| x.map_or("–".to_string(), |v| format!("{v:.1}"));
        let mean_pv = (self.n > 0).then(|| self.sum_pv / self.n as f64);
        let parts = [
            format!("{log_s:.1} s"),
            format!("{} strikes {rate:.2}/s", self.n),
            format!("E_p {} J", f(self.last_e_p)),
            format!("abnormal {:.0} %", 100.0 * self.share()),
            format!("p_v(t0) {} psig", f(mean_pv)),
        ];
        let mut line = String::new();
        for p in parts {
            let more = if line.is_empty() {
                p.clone()
            } else {
                format!("{line} | {p}")
            };
            if more.chars().count() > STATUS_COLUMNS && !line.is_empty() {
                break;
            }
            line = more;
        }
        line
    }

    fn done(&mut self) {
        if self.status {
            eprint!("\r\x1b[K");
        }
    }
}

/// A strike's row as printed live: an abnormal strike's `E|L_int` from the normal strikes so far.
/// `index`: the strike's place in `strikes.records` (its window points there).
fn live_record(r: &StrikeRecord, index: usize, strikes: &Strikes, hammer: &Hammer) -> StrikeRecord {
    let mut r = r.clone();
    if r.class == Class::Abnormal {
        let window = strikes.windows.iter().find(|w| w.record == index);
        if let (Some(m), Some(w)) = (strikes.running_mean_l_int_m(), window) {
            r.e_lint_j = lint_bound_j(hammer, w, m).ok();
        }
    }
    r
}

pub fn run(a: Args) -> Result<ExitCode> {
    if !matches!(a.norm, Norm::Trailing { .. }) {
        return usage("a live source has no whole log to normalise by: use --norm window:DUR");
    }
    if !(a.warn_abnormal.is_finite() && (0.0..=1.0).contains(&a.warn_abnormal)) {
        return usage("--warn-abnormal is a fraction from 0 to 1");
    }
    if !(a.idle.is_finite() && a.idle > 0.0 && a.idle <= MAX_IDLE_S) {
        return usage(&format!(
            "--idle must be a positive number of seconds, at most {MAX_IDLE_S:e} (a year)"
        ));
    }
    let (cfg, hammer) = a.calibration.settings(a.method, a.norm)?;
    catch_stops();
    let channels = a.channels.channels();
    let follow = wip_telemetry::follow::Follow {
        stop: &STOP,
        idle: Duration::from_secs_f64(a.idle),
        truncations: &TRUNCATIONS,
        cut_line: &CUT_LINE,
    };
    wait_for(&a.source, follow.idle);
    let src = wip_telemetry::follow::open(&a.source, follow)?;
    // The self-calibration holds the first 120 s of log (or all of a shorter one) and fits the
    // hammer gauge and c2 to them, as `wip analyze` does; the strikes follow from the start.
    // The calibration's notes printed as it ends, not repeated with the run's at the end.
    let mut printed: Vec<String> = Vec::new();
    let (src, calibration, cfg, hammer) = if cfg.self_calibration.any() {
        if std::io::stderr().is_terminal() {
            eprintln!(
                "wip watch: calibrating on the first {} s of log (the hammer gauge's zero and gain, c2); the strikes follow",
                wip_analyze::selfcal::PREFIX_S
            );
        }
        let (src, cal) = calibrate_source(src, &channels, &cfg, &hammer)?;
        let (cfg, hammer) = calibrated(&cfg, &hammer, &cal);
        let path = src.path().display().to_string();
        match &cal.fit {
            Some(f) => eprintln!(
                "wip watch: {path}: analysed with the hammer gauge zero {:+.3} ± {:.3} psi, gain {:.4} ± {:.4}, c2 {:.2} ± {:.2} kg/s (fitted to {} strike returns where not given)",
                cal.hammer_zero_psi.value,
                cal.hammer_zero_psi.sd,
                cal.hammer_gain.value,
                cal.hammer_gain.sd,
                cal.c2_kg_s.value,
                cal.c2_kg_s.sd,
                f.returns
            ),
            None => {
                printed = wip_analyze::selfcal::diagnostics(&[(path, cal.clone())], 0, 0);
                for note in &printed {
                    eprintln!("wip: warning: {note}");
                }
            }
        }
        (src, Some(cal), cfg, hammer)
    } else {
        (src, None, cfg, hammer)
    };
    let mut c = Conditioner::new(src, &channels)?;
    c.set_gauges(&cfg);
    let path = c.path().to_path_buf();
    let id = a.run_id.clone().unwrap_or_else(|| {
        if a.source == "-" {
            "stdin".to_string()
        } else {
            path.file_stem()
                .map_or("run".into(), |s| s.to_string_lossy().into_owned())
        }
    });
    let mut d = Driver::new(c.dt_s(), &cfg, &hammer, c.has_load_cell(), Exec::Live, None)?;
    // Without --out nothing needs the strikes after their row: memory stays bounded.
    d.keep_strikes(a.out.is_some());
    let mut rows = Rows::new(a.json)?;
    let mut console = Console::new(a.warn_abnormal);
    let file_name = path.display().to_string();
    let mut failure: Option<anyhow::Error> = None;
    let mut stdout_closed = false;
    let mut truncations_told = 0;
    let file = drive(c, d, &(), |new, strikes, cond| {
        console.events(&path, cond.read_report(), &cond.report());
        let cut = TRUNCATIONS.load(Ordering::SeqCst);
        if cut > truncations_told {
            truncations_told = cut;
            console.line(&format!(
                "wip: warning: {} was truncated under the reader (logrotate's copytruncate?): reading on from its start",
                path.display()
            ));
        }
        let first = strikes.records.len() - new.len();
        for (k, r) in new.iter().enumerate() {
            let live = live_record(r, first + k, strikes, &hammer);
            console.strike(&live);
            if failure.is_none() && !stdout_closed {
                match rows.write(&strike_row(&id, &file_name, &live)) {
                    Err(e) if broken_pipe(&e) => {
                        stdout_closed = true;
                        STOP.store(true, Ordering::SeqCst);
                        console.line("wip watch: standard output closed: stopping, as on Ctrl-C");
                    }
                    Err(e) => failure = Some(e),
                    Ok(()) => {}
                }
            }
        }
        let log_s = strikes.records.last().map_or(0.0, |r| r.t0_s);
        console.draw(log_s);
    });
    console.done();
    if let Some(e) = failure {
        return Err(e.context("writing the strike rows"));
    }
    if CUT_LINE.load(Ordering::SeqCst) {
        eprintln!(
            "wip: warning: {}: the input ends within a line (its last record cut): that line is left out",
            path.display()
        );
    }
    let mut file = match file? {
        Pass::Settled(f) => f,
        Pass::Rerun { pieces, of, .. } => anyhow::bail!(
            "{}: {pieces} of {of} pieces were normalised by magnitudes that the whole log's could change, and a live source cannot be read again: follow it with `--norm window:30s`, or analyse the finished file with `wip analyze`",
            path.display()
        ),
    };
    file.calibration = calibration;
    let mut code = ExitCode::SUCCESS;
    for w in file.conditioning.warnings(&file.path) {
        eprintln!("wip: warning: {w}");
    }
    if let Some(e) = file.error.take() {
        eprintln!(
            "wip: error: {} (the {} samples before it are analysed)",
            super::error_text(&e.into()),
            file.samples
        );
        code = ExitCode::from(1);
    }
    eprintln!(
        "wip watch: {} samples, {} strikes ({} abnormal)",
        file.samples, console.n, console.n_abn
    );
    if let Some(out) = &a.out {
        let info = RunInfo::named(&id);
        let run = RunPartial::from(file).finish(&info, &hammer)?;
        let provenance = serde_json::json!({
            "wip_version": env!("CARGO_PKG_VERSION"),
            "command": "watch",
            "runs": [{
                "run_id": id,
                "files": [file_name],
                "rate_hz": run.files.iter().zip(&run.rates_hz).map(|(f, &hz)| (f.clone(), hz.into())).collect::<serde_json::Map<String, serde_json::Value>>(),
                "channels": channels,
            }],
            "settings": settings_json(a.method, &cfg, a.calibration.c2_kg_s()),
        });
        print_diagnostics(std::slice::from_ref(&run), &printed);
        crate::out::write_outputs(out, std::slice::from_ref(&run), &provenance, true)
            .with_context(|| format!("{}: writing the outputs", out.display()))?;
        eprintln!("wip watch: outputs -> {}", out.display());
    }
    Ok(code)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A day of log with a million strikes and three-digit energies still fits 80 columns; a
    /// short one shows every field.
    #[test]
    fn the_status_line_fits_80_columns() {
        let mut c = Console::new(0.5);
        (c.n, c.sum_pv) = (1_568_010, 1.568e8);
        c.last_e_p = Some(110.62);
        c.recent.push_back((0.0, true));
        let long = c.status_text(864_000.0);
        assert!(long.chars().count() <= 79, "{long} ({})", long.len());
        assert_eq!(
            long,
            "864000.0 s | 1568010 strikes 1.81/s | E_p 110.6 J | abnormal 100 %"
        );
        let mut c = Console::new(0.5);
        (c.n, c.sum_pv) = (3, 290.0);
        c.last_e_p = Some(10.0);
        let short = c.status_text(2.0);
        assert_eq!(
            short,
            "2.0 s | 3 strikes 1.50/s | E_p 10.0 J | abnormal 0 % | p_v(t0) 96.7 psig"
        );
    }
}
