#!/usr/bin/env python3
"""Interop of wip's MCAP profile `wip.telemetry` with the official Python `mcap` package and,
for the protobuf message encoding, `mcap-protobuf-support` and `protobuf`.

1. Python writes a wip.telemetry file (JSON messages) from the samples of a CSV that wip made;
   wip reads it to exactly the samples of its CSV twin and of a wip-written MCAP of them.
2. The same with protobuf messages: Python builds the `wip.SampleBlock` message from its own
   descriptor (not wip's bytes), serialises it with `protobuf`, writes it with `mcap`'s writer
   (with the profile's channel metadata) and with `mcap_protobuf`'s writer; wip reads both to
   exactly the samples of the CSV.
3. Python reads wip's default (protobuf) MCAP with CRC validation, decoding every block with
   `mcap_protobuf`'s decoder, and finds the same samples, metadata and sequence numbers; the same
   for a JSON MCAP written on request (`wip convert --encoding json`).
4. A byte flipped in wip's MCAP is caught by the Python reader's CRC check.

Usage: mcap_interop.py PATH_TO_WIP_BINARY. Prints `interop: N passed, N failed`.
"""
import io
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory, timestamp_pb2
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer
from mcap_protobuf.decoder import DecoderFactory
from mcap_protobuf.writer import Writer as ProtobufWriter
from harness import WIP, read_csv, run, wip

TMP = Path(tempfile.mkdtemp(prefix="wip-interop-"))
SCHEMA = {
    "title": "wip.SampleBlock",
    "type": "object",
    "properties": {
        "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
        "sample_period_ns": {"type": "integer"},
        "values": {"type": "array", "items": {"type": ["number", "null"]}},
    },
    "required": ["timestamp", "sample_period_ns", "values"],
}




def data_lines(path):
    return [l for l in Path(path).read_text().splitlines() if not l.startswith("#")]


def same(a, b):
    return (math.isnan(a) and math.isnan(b)) or a == b


def make_log():
    csv = TMP / "twin.csv"
    wip("simulate", "--preset", "calibrated", "--strikes", "2", "--rate", "20000", "--truth", TMP / "truth.csv", "--out", csv)
    # A dropout in the middle, to carry a null.
    lines = Path(csv).read_text().splitlines()
    i = next(k for k, l in enumerate(lines) if not l.startswith("#")) + 1234
    cells = lines[i].split(",")
    cells[2] = ""
    lines[i] = ",".join(cells)
    Path(csv).write_text("\n".join(lines) + "\n")
    return csv


def sample_block_class(values_type=descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE):
    """`wip.SampleBlock` as the profile defines it (or with `values` of another type), built here
    from a descriptor of our own."""
    fdp = descriptor_pb2.FileDescriptorProto(
        name="wip/sample_block.proto", package="wip", syntax="proto3",
        dependency=["google/protobuf/timestamp.proto"])
    m = fdp.message_type.add(name="SampleBlock")
    F = descriptor_pb2.FieldDescriptorProto
    m.field.add(name="timestamp", number=1, type=F.TYPE_MESSAGE, label=F.LABEL_OPTIONAL,
                type_name=".google.protobuf.Timestamp")
    m.field.add(name="sample_period_ns", number=2, type=F.TYPE_UINT64, label=F.LABEL_OPTIONAL)
    m.field.add(name="values", number=3, type=values_type, label=F.LABEL_REPEATED)
    pool = descriptor_pool.DescriptorPool()
    pool.AddSerializedFile(timestamp_pb2.DESCRIPTOR.serialized_pb)
    pool.Add(fdp)
    fds = descriptor_pb2.FileDescriptorSet()
    fds.file.add().ParseFromString(timestamp_pb2.DESCRIPTOR.serialized_pb)
    fds.file.append(fdp)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName("wip.SampleBlock")), fds.SerializeToString()


def blocks(csv, block=1000):
    """(channel name, its metadata, sequence, first-sample ns, period ns, values) per block."""
    meta, header, rows = read_csv(csv)
    period_ns = round((rows[1][0] - rows[0][0]) * 1e9)
    for seq, start in enumerate(range(0, len(rows), block)):
        chunk = rows[start:start + block]
        t_ns = round(chunk[0][0] * 1e9)
        for c, name in enumerate(header[1:]):
            yield name, meta.get(name, {}), seq, t_ns, period_ns, [r[c + 1] for r in chunk]


def python_writes_protobuf(csv, out, values_type=descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE):
    """Protobuf messages serialised by Python, in an MCAP written by `mcap`'s writer with the
    profile's schema record and channel metadata."""
    cls, fds = sample_block_class(values_type)
    _, header, rows = read_csv(csv)
    period_ns = round((rows[1][0] - rows[0][0]) * 1e9)
    with open(out, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start(profile="wip.telemetry", library="wip interop test (python mcap + protobuf)")
        sid = w.register_schema(name="wip.SampleBlock", encoding="protobuf", data=fds)
        chans = {}
        for name, m, seq, t_ns, _, vals in blocks(csv):
            if name not in chans:
                md = {"unit": m.get("unit", ""), "sensor": m.get("sensor", ""),
                      "sample_rate_hz": repr(1e9 / period_ns), "column": name}
                chans[name] = w.register_channel(topic=m.get("topic", "/wip/" + name),
                                                 message_encoding="protobuf", schema_id=sid, metadata=md)
            msg = cls(sample_period_ns=period_ns, values=vals)
            msg.timestamp.FromNanoseconds(t_ns)
            w.add_message(channel_id=chans[name], log_time=t_ns, data=msg.SerializeToString(),
                          publish_time=t_ns, sequence=seq)
        w.finish()


def mcap_protobuf_writes(csv, out):
    """The same messages through `mcap_protobuf`'s own writer (schema from the message class; it
    writes no channel metadata)."""
    cls, _ = sample_block_class()
    with open(out, "wb") as f:
        w = ProtobufWriter(f, profile="wip.telemetry")
        for name, m, seq, t_ns, period_ns, vals in blocks(csv):
            msg = cls(sample_period_ns=period_ns, values=vals)
            msg.timestamp.FromNanoseconds(t_ns)
            w.write_message(m.get("topic", "/wip/" + name), msg, log_time=t_ns, publish_time=t_ns, sequence=seq)
        w.finish()


def python_writes(csv, out, block=1000):
    meta, header, rows = read_csv(csv)
    period_ns = round((rows[1][0] - rows[0][0]) * 1e9)
    with open(out, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start(profile="wip.telemetry", library="wip interop test (python mcap)")
        sid = w.register_schema(name="wip.SampleBlock", encoding="jsonschema", data=json.dumps(SCHEMA).encode())
        chans = []
        for name in header[1:]:
            m = meta.get(name, {})
            md = {"unit": m.get("unit", ""), "sensor": m.get("sensor", ""), "sample_rate_hz": repr(1e9 / period_ns), "column": name}
            chans.append(w.register_channel(topic=m.get("topic", "/wip/" + name), message_encoding="json", schema_id=sid, metadata=md))
        for seq, start in enumerate(range(0, len(rows), block)):
            chunk = rows[start:start + block]
            t_ns = round(chunk[0][0] * 1e9)
            for c, cid in enumerate(chans):
                vals = [None if math.isnan(r[c + 1]) else r[c + 1] for r in chunk]
                msg = {"timestamp": {"sec": t_ns // 10**9, "nsec": t_ns % 10**9}, "sample_period_ns": period_ns, "values": vals}
                w.add_message(channel_id=cid, log_time=t_ns, data=json.dumps(msg).encode(), publish_time=t_ns, sequence=seq)
        w.finish()


def test_python_written_reads_like_csv_and_wip_mcap():
    csv = make_log()
    py_mcap = TMP / "python.mcap"
    python_writes(csv, py_mcap)
    wip("convert", py_mcap, TMP / "from_python.csv")
    wip("convert", csv, TMP / "wip.mcap")
    wip("convert", TMP / "wip.mcap", TMP / "from_wip.csv")
    wip("convert", csv, TMP / "from_csv.csv")
    a, b, c = data_lines(TMP / "from_python.csv"), data_lines(TMP / "from_wip.csv"), data_lines(TMP / "from_csv.csv")
    assert len(a) > 5000, len(a)  # 2 calibrated cycles at 20 kHz: ~10k samples
    assert a == c, "python-written MCAP reads like its CSV twin"
    assert a == b, "python-written and wip-written MCAP read the same"
    assert a == data_lines(csv), "and both equal the original samples"


def test_python_written_protobuf_reads_like_csv():
    csv = TMP / "twin.csv" if (TMP / "twin.csv").exists() else make_log()
    for writer in (python_writes_protobuf, mcap_protobuf_writes):
        out = TMP / f"{writer.__name__}.mcap"
        writer(csv, out)
        wip("convert", out, TMP / f"{writer.__name__}.csv")
        got, want = data_lines(TMP / f"{writer.__name__}.csv"), data_lines(csv)
        assert len(got) > 5000, len(got)
        if writer is mcap_protobuf_writes:
            # Without `column` metadata a channel is named from its topic (`/wip/y_m` -> `wip_y_m`).
            assert got[0].split(",")[:4] == want[0].split(",")[:4], got[0]
            got, want = got[1:], want[1:]
        assert got == want, f"{writer.__name__}: the samples of the CSV"
    # With the profile's metadata the file analyses like its CSV twin.
    wip("analyze", TMP / "python_writes_protobuf.mcap", "--out", TMP / "pb_out", "--quiet", "--run-id", "x")
    wip("analyze", csv, "--out", TMP / "csv_out", "--quiet", "--run-id", "x")
    strip = lambda p: [l.split(",", 2)[2] for l in Path(p).read_text().splitlines()]
    assert strip(TMP / "pb_out" / "strikes.csv") == strip(TMP / "csv_out" / "strikes.csv")


def test_python_decodes_wip_protobuf_mcap():
    csv = TMP / "twin.csv" if (TMP / "twin.csv").exists() else make_log()
    wip_mcap = TMP / "wip_pb.mcap"
    wip("convert", csv, wip_mcap)  # the default encoding
    meta, header, rows = read_csv(csv)
    cols = {name: [] for name in header[1:]}
    seqs = {}
    with open(wip_mcap, "rb") as f:
        r = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        assert r.get_header().profile == "wip.telemetry"
        for schema, channel, message, block in r.iter_decoded_messages():
            assert schema.name == "wip.SampleBlock" and schema.encoding == "protobuf"
            assert channel.message_encoding == "protobuf"
            name = channel.metadata["column"]
            assert channel.metadata["unit"] == meta[name]["unit"]
            assert block.DESCRIPTOR.full_name == "wip.SampleBlock"
            assert message.log_time == message.publish_time == block.timestamp.ToNanoseconds()
            assert block.sample_period_ns == 50000
            seqs.setdefault(name, []).append(message.sequence)
            cols[name].extend(block.values)
    for k, name in enumerate(header[1:]):
        assert seqs[name] == list(range(len(seqs[name]))), f"{name}: sequences count blocks"
        assert len(cols[name]) == len(rows)
        bad = [i for i, (x, row) in enumerate(zip(cols[name], rows)) if not same(x, row[k + 1])]
        assert not bad, f"{name}: {len(bad)} samples differ, first at {bad[0]}"
    assert any(math.isnan(v) for v in cols[header[2]]), "the dropout is a NaN"


def test_python_reads_wip_json_mcap_with_crcs():
    csv = TMP / "twin.csv" if (TMP / "twin.csv").exists() else make_log()
    wip_mcap = TMP / "wip2.mcap"
    wip("convert", csv, wip_mcap, "--encoding", "json")
    meta, header, rows = read_csv(csv)
    cols = {name: [] for name in header[1:]}
    seqs = {}
    with open(wip_mcap, "rb") as f:
        r = make_reader(f, validate_crcs=True)
        assert r.get_header().profile == "wip.telemetry"
        for schema, channel, message in r.iter_messages():
            assert schema.name == "wip.SampleBlock" and schema.encoding == "jsonschema"
            assert channel.message_encoding == "json"
            name = channel.metadata["column"]
            assert channel.metadata["unit"] == meta[name]["unit"]
            assert float(channel.metadata["sample_rate_hz"]) == 20000.0
            body = json.loads(message.data)
            t_ns = body["timestamp"]["sec"] * 10**9 + body["timestamp"]["nsec"]
            assert message.log_time == message.publish_time == t_ns
            assert body["sample_period_ns"] == 50000
            seqs.setdefault(name, []).append(message.sequence)
            cols[name].extend(math.nan if v is None else v for v in body["values"])
        summary = r.get_summary()
        assert summary is not None and summary.chunk_indexes, "indexes present"
    for k, name in enumerate(header[1:]):
        assert seqs[name] == list(range(len(seqs[name]))), f"{name}: sequences count blocks"
        assert len(cols[name]) == len(rows)
        bad = [i for i, (x, row) in enumerate(zip(cols[name], rows)) if not same(x, row[k + 1])]
        assert not bad, f"{name}: {len(bad)} samples differ, first at {bad[0]}"


def test_python_detects_flipped_byte():
    src = TMP / "wip2.mcap"
    data = bytearray(src.read_bytes())
    data[len(data) // 2] ^= 0x40
    try:
        r = make_reader(io.BytesIO(bytes(data)), validate_crcs=True)
        for _ in r.iter_messages():
            pass
    except Exception:
        return
    raise AssertionError("a flipped byte went unnoticed")


def test_a_float_descriptor_is_refused_naming_the_field():
    # `repeated float values`, which the official decoder reads as floats: wip checks the
    # descriptor and names the field rather than reading the floats' bytes as doubles.
    csv = TMP / "twin.csv" if (TMP / "twin.csv").exists() else make_log()
    out = TMP / "float_values.mcap"
    python_writes_protobuf(csv, out, descriptor_pb2.FieldDescriptorProto.TYPE_FLOAT)
    with open(out, "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        _, _, _, block = next(r.iter_decoded_messages())
        assert len(block.values) == 1000, "the official decoder reads the floats"
    res = subprocess.run([WIP, "analyze", out, "--out", TMP / "float_out", "--quiet"],
                         capture_output=True, text=True)
    assert res.returncode == 1, res.stderr
    want = "schema `wip.SampleBlock`: it declares field 3 (`values`) as repeated float; the profile's is repeated double (write the values as repeated double, or convert the file)"
    assert want in res.stderr, res.stderr


def main():
    tests = [
        test_python_written_reads_like_csv_and_wip_mcap,
        test_python_written_protobuf_reads_like_csv,
        test_python_decodes_wip_protobuf_mcap,
        test_python_reads_wip_json_mcap_with_crcs,
        test_python_detects_flipped_byte,
        test_a_float_descriptor_is_refused_naming_the_field,
    ]
    return run("interop", tests)


if __name__ == "__main__":
    sys.exit(main())
