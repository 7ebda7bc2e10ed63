//! File output: atomic writes and streamed tables.

pub mod atomic;
pub mod table;
