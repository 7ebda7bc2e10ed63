//! The `wip.telemetry` profile: its name, schema, message encodings and the limits a reader
//! keeps to.

pub const PROFILE: &str = "wip.telemetry";
/// Sample periods a reader accepts, ns: 1 MHz to 10 Hz, the rates the analysis accepts. A
/// period near `u64::MAX` would otherwise wrap the sample times.
pub const PERIOD_RANGE_NS: (u64, u64) = (1_000, 100_000_000);
/// The schema name (also the protobuf message's full name).
pub const SCHEMA_NAME: &str = "wip.SampleBlock";
/// Longest record accepted when reading (a 1 MiB chunk compresses far below this).
pub const RECORD_LIMIT: usize = 64 << 20;
/// Most values one message may hold (the profile's blocks hold about 1000).
pub const MESSAGE_VALUES_LIMIT: usize = 1 << 20;
/// Most values waiting to be aligned, all channels together (128 MiB of samples).
pub const BUFFERED_VALUES_LIMIT: usize = 1 << 24;
/// How long the reader waits for a channel that has stopped delivering while the others go on,
/// s, and at most how many samples: past that the channel is silent (dropouts, reported).
pub const SILENCE_WAIT_S: f64 = 5.0;
pub const SILENCE_WAIT_SAMPLES: u64 = 1 << 20;
/// Before it fixes the channels, the reader reads ahead until some channel has a second message
/// and the messages span more than this, s: a channel whose first message comes within it is
/// found also in a stream, which has no summary naming every channel.
pub const DISCOVER_SPAN_S: f64 = 1.0;
pub(super) const COMMENTS: &str = "wip.comments";

pub const SCHEMA_JSON: &str = r#"{"$schema":"https://json-schema.org/draft/2020-12/schema","title":"wip.SampleBlock","type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer","minimum":0,"maximum":4294967295},"nsec":{"type":"integer","minimum":0,"maximum":999999999}},"required":["sec","nsec"]},"sample_period_ns":{"type":"integer","minimum":1},"values":{"type":"array","items":{"type":["number","null"]}}},"required":["timestamp","sample_period_ns","values"]}"#;

/// The message encoding of the `wip.SampleBlock` messages a [`McapSink`] writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Encoding {
    /// Packed doubles (8 bytes a value before compression): the default.
    #[default]
    Protobuf,
    /// JSON text (about 13 bytes a value before compression), for readers without protobuf.
    Json,
}

impl Encoding {
    /// The channel's `message_encoding`.
    pub fn as_str(self) -> &'static str {
        match self {
            Encoding::Protobuf => super::proto::ENCODING,
            Encoding::Json => "json",
        }
    }
}

/// The profile's encoding of a channel with schema `name` (`schema_encoding`) and
/// `message_encoding`, if it is one.
pub(super) fn profile_encoding(
    name: &str,
    schema_encoding: &str,
    message_encoding: &str,
) -> Option<Encoding> {
    if name != SCHEMA_NAME {
        return None;
    }
    match (schema_encoding, message_encoding) {
        ("protobuf", "protobuf") => Some(Encoding::Protobuf),
        // An empty schema encoding is MCAP's self-describing JSON.
        ("jsonschema" | "", "json") => Some(Encoding::Json),
        _ => None,
    }
}
