//! The JSON form of a `wip.SampleBlock` message, decoded with its values capped at
//! [`MESSAGE_VALUES_LIMIT`] before they are all in memory.

use serde::Deserialize;

use super::profile::MESSAGE_VALUES_LIMIT;

#[derive(Deserialize)]
pub(super) struct Stamp {
    pub(super) sec: u32,
    pub(super) nsec: u32,
}

#[derive(Deserialize)]
pub(super) struct SampleBlockMsg<V> {
    pub(super) timestamp: Stamp,
    pub(super) sample_period_ns: u64,
    pub(super) values: V,
}

/// The start of the decoding error of a message over [`MESSAGE_VALUES_LIMIT`].
pub(super) const TOO_MANY_VALUES: &str = "wip: too many values";

/// A message's values, `null` as NaN, refused past [`MESSAGE_VALUES_LIMIT`] before they are
/// all in memory.
pub(super) struct Values(pub(super) Vec<f64>);

impl<'de> Deserialize<'de> for Values {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Values;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("an array of numbers or nulls")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> std::result::Result<Values, A::Error> {
                let mut v = Vec::with_capacity(seq.size_hint().unwrap_or(0).min(4096));
                while let Some(x) = seq.next_element::<Option<f64>>()? {
                    if v.len() == MESSAGE_VALUES_LIMIT {
                        return Err(serde::de::Error::custom(TOO_MANY_VALUES));
                    }
                    v.push(x.unwrap_or(f64::NAN));
                }
                Ok(Values(v))
            }
        }
        d.deserialize_seq(V)
    }
}

/// How many values a message holds, counted without reading them as numbers (any JSON value
/// counts), refused past [`MESSAGE_VALUES_LIMIT`] as [`Values`] are.
pub(super) struct Count(pub(super) usize);

impl<'de> Deserialize<'de> for Count {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Count;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("an array of numbers or nulls")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> std::result::Result<Count, A::Error> {
                let mut n = 0usize;
                while seq.next_element::<serde::de::IgnoredAny>()?.is_some() {
                    if n == MESSAGE_VALUES_LIMIT {
                        return Err(serde::de::Error::custom(TOO_MANY_VALUES));
                    }
                    n += 1;
                }
                Ok(Count(n))
            }
        }
        d.deserialize_seq(V)
    }
}
