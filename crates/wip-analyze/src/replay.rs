//! A live source read twice: its first blocks read ahead and held for the self-calibration,
//! then given again before the rest for the analysis.

use std::path::{Path, PathBuf};

use wip_telemetry::{Block, BlockSource, ReadReport};

use crate::condition::MIN_BLOCK;

/// A block source whose first blocks were read ahead and are given again: what a live source
/// needs to be read twice, once for the self-calibration of its first stretch and once for the
/// analysis from its start ([`crate::file::calibrate_source`]).
pub struct Replay {
    held: std::collections::VecDeque<Block>,
    /// The rest of the source, or its header, path and report when the replay ends with the
    /// held blocks.
    rest: Rest,
    /// The read error that ended the read-ahead, given after the held blocks.
    error: Option<wip_telemetry::TelemetryError>,
}

enum Rest {
    Source(Box<dyn BlockSource>),
    End {
        header: wip_telemetry::Header,
        path: PathBuf,
        report: ReadReport,
    },
}

impl Replay {
    /// Read `src` ahead until at least `max_samples` samples (or its end, or an error): the
    /// source of the held blocks alone, and the whole source from its start.
    pub fn hold(mut src: Box<dyn BlockSource>, max_samples: usize) -> (Replay, Replay) {
        src.set_block_len(wip_telemetry::block_len(src.header().period_ns.max(1)).max(MIN_BLOCK));
        let (mut held, mut n, mut error) = (std::collections::VecDeque::new(), 0, None);
        while n < max_samples {
            match src.next_block() {
                Ok(Some(b)) => {
                    n += b.len();
                    held.push_back(b);
                }
                Ok(None) => break,
                Err(e) => {
                    error = Some(e);
                    break;
                }
            }
        }
        let first = Replay {
            held: held.clone(),
            rest: Rest::End {
                header: src.header().clone(),
                path: src.path().to_path_buf(),
                report: src.report().clone(),
            },
            error: None,
        };
        let whole = Replay {
            held,
            rest: Rest::Source(src),
            error,
        };
        (first, whole)
    }
}

impl BlockSource for Replay {
    fn header(&self) -> &wip_telemetry::Header {
        match &self.rest {
            Rest::Source(s) => s.header(),
            Rest::End { header, .. } => header,
        }
    }

    fn next_block(&mut self) -> wip_telemetry::Result<Option<Block>> {
        if let Some(b) = self.held.pop_front() {
            return Ok(Some(b));
        }
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        match &mut self.rest {
            Rest::Source(s) => s.next_block(),
            Rest::End { .. } => Ok(None),
        }
    }

    fn path(&self) -> &Path {
        match &self.rest {
            Rest::Source(s) => s.path(),
            Rest::End { path, .. } => path,
        }
    }

    fn report(&self) -> &ReadReport {
        match &self.rest {
            Rest::Source(s) => s.report(),
            Rest::End { report, .. } => report,
        }
    }

    fn bytes_read(&self) -> u64 {
        match &self.rest {
            Rest::Source(s) => s.bytes_read(),
            Rest::End { .. } => 0,
        }
    }

    fn describe(&self) -> Vec<String> {
        match &self.rest {
            Rest::Source(s) => s.describe(),
            Rest::End { .. } => Vec::new(),
        }
    }

    /// The held blocks hold every channel: the selection is left to [`wip_telemetry::select`].
    fn select(&mut self, _keep: &[bool]) -> bool {
        false
    }

    fn set_decode_threads(&mut self, threads: usize) {
        if let Rest::Source(s) = &mut self.rest {
            s.set_decode_threads(threads);
        }
    }

    fn set_block_len(&mut self, samples: usize) {
        if let Rest::Source(s) = &mut self.rest {
            s.set_block_len(samples);
        }
    }
}
