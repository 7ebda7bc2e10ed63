//! Integrating one stretch of a run under fixed valve and exhaust settings, switching the wall
//! [`Contact`] regime at its boundary events (discontinuity locking, see [`crate::hammer`]).

use crate::drill::{ix, Drill, ExhaustMode, Opening, Regime, State};
use crate::hammer::Contact;
use crate::rk45::{DenseStep, Direction, Event, IntegratorError, Rk45, Stats, StopReason};

/// Why a segment ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum SegmentEnd {
    EndReached,
    /// The hammer reached the bit (`y = L_max`, rising) while a strike was awaited.
    Strike,
    /// The vent reached the opening pressure.
    Opening,
}

pub(crate) struct Segment<'a> {
    pub drill: &'a Drill,
    pub solver: &'a Rk45,
    pub opening: Option<Opening>,
    pub exhaust: ExhaustMode,
    pub t_end: f64,
    pub await_strike: bool,
    /// Absolute vent pressure that opens the valve (valve closed only).
    pub open_at_pa: Option<f64>,
}

pub(crate) struct SegmentResult {
    pub t: f64,
    pub x: State,
    pub h: f64,
    /// Contact regime at the end, to carry into the next segment.
    pub contact: Contact,
    pub end: SegmentEnd,
    pub stats: Stats,
}

impl Segment<'_> {
    /// Run from `(t, x)` in `contact` with first step `h`; `observer` sees every accepted step
    /// and its regime.
    pub fn run(
        &self,
        mut t: f64,
        mut x: State,
        mut h: f64,
        mut contact: Contact,
        observer: &mut dyn FnMut(&DenseStep<'_, 7>, &Regime),
    ) -> Result<SegmentResult, IntegratorError> {
        let drill = self.drill;
        let l_max = drill.l_max_m;
        let mut stats = Stats::default();
        let top_g = |_t: f64, x: &State| x[ix::Y];
        let bit_g = move |_t: f64, x: &State| x[ix::Y] - l_max;
        let open_at = self.open_at_pa.unwrap_or(f64::INFINITY);
        let open_g = move |_t: f64, x: &State| x[ix::P_V] - open_at;
        loop {
            if self.open_at_pa.is_some() && x[ix::P_V] >= open_at {
                // Already above the opening pressure: the valve opens at once.
                return Ok(SegmentResult {
                    t,
                    x,
                    h,
                    contact,
                    end: SegmentEnd::Opening,
                    stats,
                });
            }
            let regime = Regime {
                opening: self.opening,
                exhaust: self.exhaust,
                contact,
            };
            // Events of this regime: [wall boundary events..., opening].
            let mut evs: Vec<Event<'_, 7>> = Vec::with_capacity(3);
            match contact {
                Contact::Free => {
                    evs.push(Event::new(&bit_g, Direction::Rising));
                    evs.push(Event::new(&top_g, Direction::Falling));
                }
                Contact::Top => evs.push(Event::new(&top_g, Direction::Rising)),
                Contact::Bit => evs.push(Event::new(&bit_g, Direction::Falling)),
            }
            let open_ix = evs.len();
            if self.open_at_pa.is_some() {
                evs.push(Event::new(&open_g, Direction::Rising));
            }
            let sol = self
                .solver
                .with_first_step(h.min(self.solver.max_step()))
                .solve(
                    |tt, xx: &State| drill.rhs(tt, xx, &regime),
                    t,
                    x,
                    self.t_end,
                    &evs,
                    &mut |st| observer(st, &regime),
                )?;
            stats += sol.stats;
            h = sol.last_h;
            t = sol.t;
            x = sol.y;
            match sol.stop {
                StopReason::EndReached => {
                    return Ok(SegmentResult {
                        t,
                        x,
                        h,
                        contact,
                        end: SegmentEnd::EndReached,
                        stats,
                    })
                }
                StopReason::Event { index } if index == open_ix => {
                    return Ok(SegmentResult {
                        t,
                        x,
                        h,
                        contact,
                        end: SegmentEnd::Opening,
                        stats,
                    });
                }
                StopReason::Event { index } => {
                    let (next, struck) = match (contact, index) {
                        (Contact::Free, 0) => (Contact::Bit, self.await_strike),
                        (Contact::Free, _) => (Contact::Top, false),
                        (Contact::Top, _) | (Contact::Bit, _) => (Contact::Free, false),
                    };
                    contact = next;
                    if struck {
                        return Ok(SegmentResult {
                            t,
                            x,
                            h,
                            contact,
                            end: SegmentEnd::Strike,
                            stats,
                        });
                    }
                }
            }
        }
    }
}
