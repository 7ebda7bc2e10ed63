//! What every format shares: blocks and their sources, the row machinery of the text formats,
//! errors, units, time ranges, the channel mapping, format recognition and atomic output. No
//! file here knows a format's reader.

pub mod atomic;
pub mod block;
pub mod channels;
pub mod error;
pub mod format;
pub mod range;
pub mod rows;
pub mod text;
pub mod units;
