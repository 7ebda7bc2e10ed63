pub mod analyze;
pub mod calibrate;
pub mod compare;
pub mod convert;
pub mod inspect;
pub mod manifest;
pub mod mse;
pub mod options;
pub mod plot;
pub mod progress;
pub mod simulate;
pub mod watch;

/// An error and its causes on one line, `outer: cause: root`.
pub fn error_text(e: &anyhow::Error) -> String {
    format!("{e:#}")
}

#[cfg(test)]
mod tests {
    use super::error_text;
    use wip_model::rk45::IntegratorError;
    use wip_model::ModelError;

    /// The model's integrator error is part of its message: printed once.
    #[test]
    fn a_cause_already_in_the_message_is_printed_once() {
        let e = ModelError::Integrator {
            cycle: 0,
            phase: "strike",
            error: IntegratorError::StepSizeUnderflow { t: 0.0, h: 4e-16 },
        };
        let e = anyhow::Error::new(e).context("--strikes");
        assert_eq!(
            error_text(&e),
            "--strikes: integrator failed in cycle 0 (strike): step size underflow at t = 0 s (h = 4e-16 s)"
        );
        // Other chains print every cause, as `{:#}` does.
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "gone");
        let e = anyhow::Error::new(io).context("a.csv: cannot open");
        assert_eq!(error_text(&e), "a.csv: cannot open: gone");
        assert_eq!(error_text(&e), format!("{e:#}"));
    }
}
