//! TDMS metadata values: a bounds-checked reader of a segment's metadata bytes, and the
//! property values it decodes (numbers, strings, booleans, timestamps).

use super::types::type_name;

/// Seconds from 1904-01-01 (the TDMS epoch) to 1970-01-01.
const EPOCH_1904_TO_UNIX_S: i64 = 2_082_844_800;

/// A property value.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Prop {
    Num(f64),
    Str(String),
    Bool(bool),
    /// Seconds since 1904-01-01 UTC and fractions of 2^-64 s.
    Time(i64, u64),
    /// Complex numbers: kept as their presence only.
    Other,
}

impl Prop {
    pub(super) fn num(&self) -> Option<f64> {
        match self {
            Prop::Num(x) => Some(*x),
            _ => None,
        }
    }

    pub(super) fn text(&self) -> Option<&str> {
        match self {
            Prop::Str(s) => Some(s),
            _ => None,
        }
    }

    pub(super) fn show(&self) -> String {
        match self {
            Prop::Num(x) => format!("{x}"),
            Prop::Str(s) => s.clone(),
            Prop::Bool(b) => b.to_string(),
            Prop::Time(s, f) => iso_utc(*s, *f),
            Prop::Other => "(complex)".to_string(),
        }
    }
}

/// A timestamp (seconds since 1904, 2^-64 fractions) in nanoseconds since 1904.
pub(super) fn time_ns(sec: i64, frac: u64) -> i128 {
    sec as i128 * 1_000_000_000 + ((frac as u128 * 1_000_000_000 + (1 << 63)) >> 64) as i128
}

/// A timestamp as ISO 8601 UTC with nanoseconds.
fn iso_utc(sec: i64, frac: u64) -> String {
    iso_utc_ns(time_ns(sec, frac))
}

/// Nanoseconds since 1904 as ISO 8601 UTC.
pub(super) fn iso_utc_ns(ns_1904: i128) -> String {
    let ns = ns_1904 - EPOCH_1904_TO_UNIX_S as i128 * 1_000_000_000;
    let secs = ns.div_euclid(1_000_000_000) as i64;
    let sub = ns.rem_euclid(1_000_000_000);
    let (days, tod) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}.{sub:09}Z",
        tod / 3600,
        tod / 60 % 60,
        tod % 60
    )
}

/// Bounds-checked reader of a segment's metadata.
pub(super) struct Meta<'a> {
    buf: &'a [u8],
    pub(super) pos: usize,
    be: bool,
}

impl<'a> Meta<'a> {
    pub(super) fn new(buf: &'a [u8], be: bool) -> Self {
        Self { buf, pos: 0, be }
    }

    pub(super) fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        if self.buf.len() - self.pos < n {
            return Err(format!(
                "metadata ends {} bytes early (a damaged length)",
                n - (self.buf.len() - self.pos)
            ));
        }
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn bytes<const N: usize>(&mut self) -> Result<[u8; N], String> {
        let mut b = [0u8; N];
        b.copy_from_slice(self.take(N)?);
        Ok(b)
    }

    pub(super) fn u32(&mut self) -> Result<u32, String> {
        let b = self.bytes::<4>()?;
        Ok(if self.be {
            u32::from_be_bytes(b)
        } else {
            u32::from_le_bytes(b)
        })
    }

    pub(super) fn u64(&mut self) -> Result<u64, String> {
        let b = self.bytes::<8>()?;
        Ok(if self.be {
            u64::from_be_bytes(b)
        } else {
            u64::from_le_bytes(b)
        })
    }

    pub(super) fn string(&mut self) -> Result<String, String> {
        let n = self.u32()? as usize;
        let b = self.take(n)?;
        Ok(String::from_utf8_lossy(b).into_owned())
    }

    pub(super) fn prop(&mut self, code: u32) -> Result<Prop, String> {
        macro_rules! num {
            ($t:ty, $n:expr) => {{
                let b = self.bytes::<$n>()?;
                Prop::Num(if self.be {
                    <$t>::from_be_bytes(b)
                } else {
                    <$t>::from_le_bytes(b)
                } as f64)
            }};
        }
        Ok(match code {
            1 => num!(i8, 1),
            2 => num!(i16, 2),
            3 => num!(i32, 4),
            4 => num!(i64, 8),
            5 => num!(u8, 1),
            6 => num!(u16, 2),
            7 => num!(u32, 4),
            8 => num!(u64, 8),
            9 | 0x19 => num!(f32, 4),
            10 | 0x1A => num!(f64, 8),
            0x20 => Prop::Str(self.string()?),
            0x21 => Prop::Bool(self.take(1)?[0] != 0),
            0x44 => {
                let (a, b) = (self.u64()?, self.u64()?);
                // Little endian: fractions first, then seconds; big endian the other way round.
                if self.be {
                    Prop::Time(a as i64, b)
                } else {
                    Prop::Time(b as i64, a)
                }
            }
            0x08_000C => {
                self.take(8)?;
                Prop::Other
            }
            0x10_000D => {
                self.take(16)?;
                Prop::Other
            }
            other => {
                return Err(format!(
                    "a property of type {} cannot be read",
                    type_name(other)
                ))
            }
        })
    }
}
