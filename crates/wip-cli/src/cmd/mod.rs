pub mod analyze;
pub mod calibrate;
pub mod compare;
pub mod convert;
pub mod inspect;
pub mod mse;
pub mod plot;
pub mod simulate;
