//! `wip-model`: the reduced-order physics model of JPL's wireline pneumatic (WiP) percussive
//! drill (paper `sec:model`).
//!
//! * [`rk45`]: Dormand–Prince 5(4) integrator with dense output and event location.
//! * [`params`]: every entry of `tab:parametersTable`, presets `ideal`, `calibrated`, `mars`.
//! * [`chambers`], [`hammer`], [`valve`]: one function per equation of `sec:SubFlowThermoDynamics`.
//! * [`drill`]: the coupled right-hand side of `alg:PressureHammerEOM`.
//! * [`strike`]: one strike from a valve opening; [`cycles`]: thousands of cycles.
//! * [`sensors`]: instrument models for synthetic telemetry; [`rng`]: its seeded generator.
//!
//! ```
//! use wip_model::{Drill, Preset, simulate_strike, StrikeOptions};
//! let drill = Drill::new(Preset::Ideal.params()).unwrap();
//! let s = simulate_strike(&drill, &StrikeOptions::default(), &mut |_| {}).unwrap();
//! let t_h = s.t_h_s.unwrap();
//! assert!(t_h > 0.008 && t_h < 0.0095, "paper: 8.8 ms at 100 psi, got {t_h}");
//! ```

pub mod chambers;
pub mod cycles;
pub mod drill;
pub mod gas;
pub mod hammer;
pub mod params;
pub mod reproduce;
pub mod rk45;
pub mod rng;
mod roots;
mod segment;
pub mod sensors;
pub mod strike;
pub mod trace;
pub mod valve;

pub use cycles::{
    simulate_cycles, simulate_cycles_states, CycleConfig, CycleInputs, CycleRun, ExhaustPolicy,
    StrikeTruth,
};
pub use drill::{Drill, ExhaustMode, Opening, Regime, State};
pub use gas::Gas;
pub use hammer::Contact;
pub use params::{EnergyClosure, LcCase, ParamError, Params, Preset, ValveLaw, PA_PER_PSI};
pub use roots::brent;
pub use strike::{simulate_strike, ModelError, StrikeOptions, StrikeResult, DEFAULT_RTOL};
pub use trace::Sample;
