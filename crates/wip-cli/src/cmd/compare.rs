//! `wip compare BASELINE NEW`: the comparison of [`crate::compare`] on two output directories,
//! its exit code 0 or 3 (beyond tolerance).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

use crate::compare::{compare_dirs, exit_code, CompareOpts};

/// Compare two `wip analyze` output directories run by run: every summary field within its
/// tolerance, and the strike tables strike by strike.
#[derive(Debug, clap::Args)]
#[command(after_help = AFTER_HELP)]
pub struct Args {
    /// The reference outputs (e.g. testdata/golden): summary.json and strikes.csv.
    baseline: PathBuf,
    /// The outputs to check, from the same campaign.
    new: PathBuf,
    #[command(flatten)]
    opts: CompareOpts,
    /// Nothing on stderr (the table still goes to stdout).
    #[arg(long, short)]
    quiet: bool,
}

const AFTER_HELP: &str = "\
Runs are matched by run_id, or as --pair BASE=NEW says (runs of different ids; repeatable);
runs that pair with nothing are named on stderr. Every summary field is compared; what moved beyond its tolerance
is printed as a table (run, field, baseline, new, change, tolerance). Nothing is printed on
stdout when everything is within tolerance.

Default tolerances (relative to the baseline's value unless absolute):
  counts        n_*, samples                          exact
  energies      e_*, sum_* (J)                        1 %
  times         *_s, *_s_* (s)                        1 %
  pressures     *_psig*, ucs_mpa                      1 %
  lengths       *_m, *_m_* (m)                        1 %
  MSE           mse_* (MJ/m3)                         2 %
  rates         *_hz, rop_m_per_h                     1 %
  text          simulant exact; files ignored (paths differ between machines)
A value missing on one side and present on the other is a difference, and so is a run on one
side only. A relative tolerance of a baseline value 0 admits 0 only.

Strikes (strikes.csv): matched per file by t0_s within 5 ms (--tol t0_s=2ms). Lost, added
and re-classified strikes are differences, listed with their times. Per matched strike, the
energy (E_p, or E|L_int for an abnormal strike) within 5 % (--tol strike_e_j=0.2J).

Tolerance values: N% (relative); N with a unit that fits the field: s, ms, us for times; J,
mJ, kJ for energies; psi, psig for pressures; MPa for ucs_mpa; m, mm, um for lengths; MJ/m3
for MSE; Hz for rates; m/h for ROP; a bare N is absolute in the field's own unit (counts:
a number of strikes or samples); `exact`; `ignore`. An unknown field or a unit that does not
fit it is a usage error.

Exit codes: 0 all within tolerance; 3 something beyond tolerance; 1 an input cannot be read
(a missing or damaged summary.json or strikes.csv; the message names the file) or an output
cannot be written; 2 usage error. The --junit and --markdown files are written atomically,
whether or not something moved (not when an input cannot be read).

Examples:
  wip compare testdata/golden results
  wip compare testdata/golden results --tol e_p_j_mean=0.5% --tol t_hp_s_mean=0.1ms
  wip compare testdata/golden results --junit results/junit.xml --markdown results/compare.md
  wip compare old_results new_results --pair rock1k=rock-run-2
  wip analyze --manifest testdata/campaign.toml --out results --baseline testdata/golden";

pub fn run(a: Args) -> Result<ExitCode> {
    if let Some(msg) = crate::compare::report_clash(&a.opts, &[&a.baseline, &a.new]) {
        eprintln!("wip compare: {msg}");
        eprintln!("Try `wip compare --help`.");
        return Ok(ExitCode::from(2));
    }
    let beyond = compare_dirs(&a.baseline, &a.new, &a.opts, a.quiet)?;
    Ok(exit_code(beyond))
}
