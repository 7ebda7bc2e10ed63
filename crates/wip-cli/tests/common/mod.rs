//! Helpers shared by the CLI's integration tests.

use std::path::Path;

/// An MCAP file of one channel on `/wip/vent_pressure` carrying one message `data`, with the
/// given profile, schema (name, encoding) and message encoding: the foreign files `wip` refuses.
pub fn one_message_mcap(
    path: &Path,
    profile: &str,
    schema: (&str, &str),
    encoding: &str,
    data: &[u8],
) {
    let f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = mcap::WriteOptions::new()
        .profile(profile)
        .create(f)
        .unwrap();
    let s = w.add_schema(schema.0, schema.1, b"{}").unwrap();
    let ch = w
        .add_channel(s, "/wip/vent_pressure", encoding, &Default::default())
        .unwrap();
    w.write_to_known_channel(
        &mcap::records::MessageHeader {
            channel_id: ch,
            sequence: 0,
            log_time: 0,
            publish_time: 0,
        },
        data,
    )
    .unwrap();
    w.finish().unwrap();
}
