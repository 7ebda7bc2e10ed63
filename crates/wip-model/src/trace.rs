//! Sampling a model run on a fixed-rate grid from the integrator's dense output.

use crate::drill::{ix, Drill, Regime, State};
use crate::rk45::DenseStep;

/// One sample of the model's signals, SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub t_s: f64,
    pub p_v_pa: f64,
    pub p_h_pa: f64,
    pub p_e_pa: f64,
    pub y_m: f64,
    pub ydot_m_s: f64,
    pub t_h_k: f64,
    /// Net hammer force `F_h`.
    pub f_h_n: f64,
    pub a_v1_m2: f64,
}

/// What a [`Sampler`] hands on at each of its times.
enum Sink<'s> {
    /// The model's signals ([`sample`]).
    Samples(&'s mut dyn FnMut(&Sample)),
    /// The state alone, `(t, x)`: no diagnostics are evaluated (in the quasi-steady rest phase
    /// each costs a root search), so it is much cheaper.
    States(&'s mut dyn FnMut(f64, &State)),
}

/// Emits samples at `t = n / rate` for every `n` whose time falls in an accepted step.
pub struct Sampler<'s> {
    rate_hz: f64,
    next_n: u64,
    sink: Sink<'s>,
}

impl<'s> Sampler<'s> {
    pub fn new(rate_hz: f64, sink: &'s mut dyn FnMut(&Sample)) -> Self {
        Self {
            rate_hz,
            next_n: 0,
            sink: Sink::Samples(sink),
        }
    }

    /// A sampler of the state alone on the same grid.
    pub fn states(rate_hz: f64, sink: &'s mut dyn FnMut(f64, &State)) -> Self {
        Self {
            rate_hz,
            next_n: 0,
            sink: Sink::States(sink),
        }
    }

    fn emit(&mut self, drill: &Drill, t: f64, x: &State, r: &Regime) {
        match &mut self.sink {
            Sink::Samples(f) => f(&sample(drill, t, x, r)),
            Sink::States(f) => f(t, x),
        }
    }

    fn t_of(&self, n: u64) -> f64 {
        n as f64 / self.rate_hz
    }

    /// Emit the sample at the start time if it lies on the grid (`t = 0`).
    pub fn start(&mut self, drill: &Drill, t: f64, x: &State, r: &Regime) {
        if self.next_n == 0 && t <= 0.0 {
            self.emit(drill, t, x, r);
            self.next_n = 1;
        }
    }

    /// Emit every grid sample in `(t_old, t_new]` of the step.
    pub fn step(&mut self, drill: &Drill, st: &DenseStep<'_, 7>, r: &Regime) {
        loop {
            let t = self.t_of(self.next_n);
            if t > st.t_new {
                break;
            }
            if t >= st.t_old {
                let x = st.eval(t);
                self.emit(drill, t, &x, r);
            }
            self.next_n += 1;
        }
    }
}

/// The sample at one state (no side effect on the integration).
pub fn sample(drill: &Drill, t: f64, x: &State, r: &Regime) -> Sample {
    let d = drill.diagnose(t, x, r);
    Sample {
        t_s: t,
        p_v_pa: x[ix::P_V],
        p_h_pa: d.p_h_pa,
        p_e_pa: d.p_e_pa,
        y_m: x[ix::Y],
        ydot_m_s: x[ix::YDOT],
        t_h_k: x[ix::T_H],
        f_h_n: d.f_h_n,
        a_v1_m2: d.a_v1_m2,
    }
}
