//! Progress bars of the long commands (indicatif, on stderr), hidden when stderr is not a
//! terminal or with `--quiet`: `wip analyze`'s ([`Progress`]: bytes read over the passes,
//! samples and strikes so far, ETA) and a plain [`Bar`] of a count (`wip simulate`'s cycles,
//! `wip convert`'s bytes, `wip calibrate`'s files).

use std::io::IsTerminal;
use std::sync::atomic::{AtomicU64, Ordering};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

pub struct Progress {
    bar: Option<ProgressBar>,
    samples: AtomicU64,
    strikes: AtomicU64,
}

/// A bar drawn 4 times a second on stderr with `template`, when stderr is a terminal and the
/// command is not quiet.
fn styled(total: u64, template: &str, quiet: bool) -> Option<ProgressBar> {
    (!quiet && std::io::stderr().is_terminal()).then(|| {
        let b = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr_with_hz(4));
        b.set_style(
            ProgressStyle::with_template(template)
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
        );
        b
    })
}

/// What a [`Bar`] counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Count {
    Bytes,
    /// Items named by the word (`cycles`, `files`).
    Items(&'static str),
}

/// A plain progress bar of one long command.
pub struct Bar(Option<ProgressBar>);

impl Bar {
    pub fn new(total: u64, count: Count, quiet: bool) -> Self {
        let template = match count {
            Count::Bytes => {
                "{elapsed_precise} [{bar:30}] {binary_bytes}/{binary_total_bytes}, ETA {eta}"
                    .to_string()
            }
            Count::Items(what) => {
                format!("{{elapsed_precise}} [{{bar:30}}] {{pos}}/{{len}} {what}, ETA {{eta}}")
            }
        };
        Self(styled(total, &template, quiet))
    }

    pub fn set(&self, pos: u64) {
        if let Some(b) = &self.0 {
            b.set_position(pos);
        }
    }

    pub fn inc(&self, n: u64) {
        if let Some(b) = &self.0 {
            b.inc(n);
        }
    }

    /// Print a line on stderr, above the bar.
    pub fn line(&self, text: &str) {
        match &self.0 {
            Some(b) => b.suspend(|| eprintln!("{text}")),
            None => eprintln!("{text}"),
        }
    }

    /// Run `f` (which prints) with the bar out of the way.
    pub fn suspend<R>(&self, f: impl FnOnce() -> R) -> R {
        match &self.0 {
            Some(b) => b.suspend(f),
            None => f(),
        }
    }

    pub fn finish(&self) {
        if let Some(b) = &self.0 {
            b.finish_and_clear();
        }
    }
}

impl Drop for Bar {
    fn drop(&mut self) {
        self.finish();
    }
}

impl Progress {
    /// `total_bytes`: the files' sizes; each is read `passes` times (a pass repeated because a
    /// single pass could not settle the normalisation is not counted).
    pub fn new(total_bytes: u64, passes: u64, quiet: bool) -> Self {
        let template = if passes == 1 {
            "{elapsed_precise} [{bar:30}] {binary_bytes}/{binary_total_bytes} read, {msg}, ETA {eta}".to_string()
        } else {
            format!("{{elapsed_precise}} [{{bar:30}}] {{binary_bytes}}/{{binary_total_bytes}} read ({passes} passes), {{msg}}, ETA {{eta}}")
        };
        let bar = styled(passes * total_bytes, &template, quiet);
        Self {
            bar,
            samples: AtomicU64::new(0),
            strikes: AtomicU64::new(0),
        }
    }

    fn message(&self) {
        if let Some(b) = &self.bar {
            b.set_message(format!(
                "{:.1} M samples analysed, {} strikes",
                self.samples.load(Ordering::Relaxed) as f64 * 1e-6,
                self.strikes.load(Ordering::Relaxed)
            ));
        }
    }

    pub fn bytes(&self, n: u64) {
        if let Some(b) = &self.bar {
            b.inc(n);
        }
    }

    pub fn samples(&self, n: u64) {
        self.samples.fetch_add(n, Ordering::Relaxed);
        self.message();
    }

    pub fn strikes(&self, n: u64) {
        self.strikes.fetch_add(n, Ordering::Relaxed);
        self.message();
    }

    /// Print a line above the bar (or plainly without one).
    pub fn println(&self, line: &str) {
        match &self.bar {
            Some(b) => b.println(line),
            None => eprintln!("{line}"),
        }
    }

    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

impl wip_analyze::driver::Observer for Progress {
    fn bytes(&self, n: u64) {
        Progress::bytes(self, n);
    }

    fn samples(&self, n: u64) {
        Progress::samples(self, n);
    }

    fn more(&self, n: u64) {
        if let Some(b) = &self.bar {
            b.inc_length(n);
        }
    }
}

/// A batch's notices as `wip analyze` prints them, above the bar.
impl wip_analyze::batch::BatchObserver for Progress {
    fn notice(&self, _run: &wip_analyze::run::RunInfo, n: wip_analyze::batch::Notice) {
        use wip_analyze::batch::Notice;
        let text = |e: wip_analyze::FileError| crate::cmd::error_text(&e.into());
        let line = match n {
            Notice::Warning(w) => format!("wip: warning: {w}"),
            Notice::Note(t) => format!("wip: {t}"),
            Notice::Truncated { error, samples } => format!(
                "wip: error: {} (the {samples} samples before it are analysed)",
                text(error)
            ),
            Notice::Skipped(e) => format!("wip: error: {} (file skipped)", text(e)),
        };
        self.println(&line);
    }

    fn file_done(&self, strikes: u64, last: bool) {
        self.strikes(strikes);
        if !last {
            crate::release_freed_memory();
        }
    }
}
