//! The MCAP writer of the `wip.telemetry` profile: zstd chunks, one channel per sensor,
//! protobuf or JSON messages.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use mcap::records::{MessageHeader, Metadata};

use crate::core::atomic::AtomicFile;
use crate::core::block::{Block, Header};
use crate::core::error::{ErrorKind, McapKind, Position, Result, TelemetryError};

use super::profile::{Encoding, COMMENTS, PROFILE, SCHEMA_JSON, SCHEMA_NAME};
use super::proto;

/// Streaming MCAP writer of the `wip.telemetry` profile.
pub struct McapSink {
    file: AtomicFile,
    writer: mcap::Writer<BufWriter<File>>,
    ids: Vec<u16>,
    seq: Vec<u32>,
    period_ns: u64,
    encoding: Encoding,
    buf: String,
    bytes: Vec<u8>,
}

impl McapSink {
    /// A writer of protobuf messages ([`Encoding::Protobuf`]).
    pub fn create(path: &Path, header: &Header) -> Result<Self> {
        Self::create_with(path, header, Encoding::default())
    }

    pub fn create_with(path: &Path, header: &Header, encoding: Encoding) -> Result<Self> {
        let mut file = AtomicFile::create(path)?;
        let w = file.take();
        let ctx = |e: mcap::McapError| {
            TelemetryError::new(
                path,
                Position::File,
                ErrorKind::Write(format!("cannot write MCAP: {e}")),
            )
        };
        let mut writer = mcap::WriteOptions::new()
            .profile(PROFILE)
            .library(format!("wip {}", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(1 << 20))
            .create(w)
            .map_err(ctx)?;
        if !header.comments.is_empty() {
            let metadata = header
                .comments
                .iter()
                .enumerate()
                .map(|(i, c)| (format!("{i:04}"), c.clone()))
                .collect();
            writer
                .write_metadata(&Metadata {
                    name: COMMENTS.into(),
                    metadata,
                })
                .map_err(ctx)?;
        }
        let schema = match encoding {
            Encoding::Protobuf => {
                writer.add_schema(SCHEMA_NAME, proto::ENCODING, &proto::file_descriptor_set())
            }
            Encoding::Json => writer.add_schema(SCHEMA_NAME, "jsonschema", SCHEMA_JSON.as_bytes()),
        }
        .map_err(ctx)?;
        let mut ids = Vec::new();
        for ch in &header.channels {
            let mut meta = BTreeMap::new();
            meta.insert("unit".to_string(), ch.unit.clone());
            meta.insert(
                "sample_rate_hz".to_string(),
                format!("{:?}", header.rate_hz()),
            );
            meta.insert("sensor".to_string(), ch.sensor.clone());
            meta.insert("column".to_string(), ch.name.clone());
            ids.push(
                writer
                    .add_channel(schema, &ch.topic, encoding.as_str(), &meta)
                    .map_err(ctx)?,
            );
        }
        let n = ids.len();
        Ok(Self {
            file,
            writer,
            ids,
            seq: vec![0; n],
            period_ns: header.period_ns,
            encoding,
            buf: String::new(),
            bytes: Vec::new(),
        })
    }

    pub fn write_block(&mut self, b: &Block) -> Result<()> {
        use std::fmt::Write as _;
        let target = self.file.target();
        let err = |kind: ErrorKind| TelemetryError::new(target, Position::File, kind);
        if b.t0_ns < 0 {
            return Err(err(McapKind::NegativeTime { t0_ns: b.t0_ns }.into()));
        }
        let t = b.t0_ns as u64;
        let (sec, nsec) = (t / 1_000_000_000, t % 1_000_000_000);
        if sec > u32::MAX as u64 {
            return Err(err(McapKind::TimeTooLarge { sec }.into()));
        }
        for (c, values) in b.values.iter().enumerate() {
            let data: &[u8] = match self.encoding {
                Encoding::Protobuf => {
                    self.bytes.clear();
                    proto::encode(&mut self.bytes, b.t0_ns, self.period_ns, values);
                    &self.bytes
                }
                Encoding::Json => {
                    self.buf.clear();
                    let _ = write!(
                        self.buf,
                        r#"{{"timestamp":{{"sec":{sec},"nsec":{nsec}}},"sample_period_ns":{},"values":["#,
                        self.period_ns
                    );
                    for (i, x) in values.iter().enumerate() {
                        if i > 0 {
                            self.buf.push(',');
                        }
                        if x.is_finite() {
                            let _ = write!(self.buf, "{x:?}");
                        } else {
                            self.buf.push_str("null");
                        }
                    }
                    self.buf.push_str("]}");
                    self.buf.as_bytes()
                }
            };
            let header = MessageHeader {
                channel_id: self.ids[c],
                sequence: self.seq[c],
                log_time: t,
                publish_time: t,
            };
            self.writer
                .write_to_known_channel(&header, data)
                .map_err(|e| err(ErrorKind::Write(format!("MCAP write failed: {e}"))))?;
            self.seq[c] += 1;
        }
        Ok(())
    }

    /// Write the summary, indexes and footer (explicitly: the crate's Drop swallows errors) and
    /// move the file into place.
    pub fn finish(mut self) -> Result<()> {
        self.writer.finish().map_err(|e| {
            TelemetryError::new(
                self.file.target(),
                Position::File,
                ErrorKind::Write(format!("cannot finish MCAP: {e}")),
            )
        })?;
        let w = self.writer.into_inner();
        self.file.commit_file(w)
    }
}
