#!/usr/bin/env python3
"""Reads an MCAP file with the official PyPI `mcap` package, an implementation independent of ours.

Usage: mcap_independent_reader.py FILE

Prints {"topic": message_count, ...} as JSON on stdout and exits 0 when the file reads cleanly; on any
error (exception, CRC mismatch, summary that disagrees with the messages) prints it on stderr and exits 1.
Checks, all with CRC validation on:
  - the seeking reader (footer, summary, chunk indexes): iter_messages() in log_time order;
  - the summary's Statistics: message count, time range and per-channel counts against what was read;
  - the streaming reader (every record from start to end, including the Data End's data-section CRC);
  - the Chunk Index and Message Index records, which the readers above do not need: each chunk index must
    locate its chunk (same times, sizes, compression) and its message indexes, and each message index entry
    must point at a Message record of its channel and log_time inside the uncompressed chunk, every message
    of the chunk indexed exactly once.
Run it with the virtualenv that deploy/setup-test-tools.sh makes: .venv-test/bin/python.
"""
import collections
import io
import json
import struct
import sys

from mcap.reader import NonSeekingReader, make_reader
from mcap.records import Chunk, MessageIndex
from mcap.stream_reader import StreamReader, get_chunk_data_stream


def fail(path, what):
    print(f"{path}: {what}", file=sys.stderr)
    sys.exit(1)


def read_seeking(path):
    """Counts per topic and the log_time range through the summary and chunk index."""
    counts = collections.Counter()
    per_channel = collections.Counter()
    times = []
    last = None
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        if summary is None:
            fail(path, "no summary section")
        for _schema, channel, message in reader.iter_messages(log_time_order=True):
            if last is not None and message.log_time < last:
                fail(path, f"messages out of log_time order: {message.log_time} after {last}")
            last = message.log_time
            counts[channel.topic] += 1
            per_channel[channel.id] += 1
            times.append(message.log_time)
    return summary, counts, per_channel, times


def check_statistics(path, summary, per_channel, times):
    stats = summary.statistics
    if stats is None:
        fail(path, "summary has no Statistics record")
    if stats.message_count != len(times):
        fail(path, f"statistics say {stats.message_count} messages, read {len(times)}")
    if times and (stats.message_start_time != min(times) or stats.message_end_time != max(times)):
        fail(path, f"statistics time range [{stats.message_start_time}, {stats.message_end_time}] "
                   f"!= messages' [{min(times)}, {max(times)}]")
    declared = {cid: n for cid, n in stats.channel_message_counts.items() if n}
    if declared != dict(per_channel):
        fail(path, f"channel_message_counts {declared} != read {dict(per_channel)}")
    if stats.chunk_count != len(summary.chunk_indexes):
        fail(path, f"statistics say {stats.chunk_count} chunks, summary indexes {len(summary.chunk_indexes)}")


def record_at(path, data, offset, length, kind):
    """Parses the one record of type `kind` at data[offset:offset+length] with the mcap package."""
    if offset + length > len(data):
        fail(path, f"{kind.__name__} at {offset}+{length} is past the end of the file")
    stream = StreamReader(io.BytesIO(data[offset:offset + length]), skip_magic=True, emit_chunks=True)
    record = next(iter(stream.records), None)
    if not isinstance(record, kind):
        fail(path, f"expected a {kind.__name__} at offset {offset}, found {type(record).__name__}")
    return record


def check_indexes(path, summary):
    with open(path, "rb") as f:
        data = f.read()
    for ci in summary.chunk_indexes:
        chunk = record_at(path, data, ci.chunk_start_offset, ci.chunk_length, Chunk)
        where = f"chunk at offset {ci.chunk_start_offset}"
        for field in ("message_start_time", "message_end_time", "compression", "uncompressed_size"):
            if getattr(chunk, field) != getattr(ci, field):
                fail(path, f"{where}: chunk index {field} {getattr(ci, field)} != chunk's {getattr(chunk, field)}")
        if len(chunk.data) != ci.compressed_size:
            fail(path, f"{where}: compressed_size {ci.compressed_size} != {len(chunk.data)}")
        stream, size = get_chunk_data_stream(chunk, validate_crc=True)
        records = stream.read(size)
        messages = {}  # offset -> (channel_id, log_time) of every Message record in the chunk
        pos = 0
        while pos < len(records):
            opcode, length = struct.unpack_from("<BQ", records, pos)
            if opcode == 0x05:
                channel_id, _seq, log_time = struct.unpack_from("<HIQ", records, pos + 9)
                messages[pos] = (channel_id, log_time)
            pos += 9 + length
        indexed = {}
        mi_end = ci.chunk_start_offset + ci.chunk_length
        if mi_end + ci.message_index_length > len(data):
            fail(path, f"{where}: message indexes run past the end of the file")
        for channel_id, offset in ci.message_index_offsets.items():
            if not mi_end <= offset < mi_end + ci.message_index_length:
                fail(path, f"{where}: message index of channel {channel_id} at {offset} is outside the "
                           f"[{mi_end}, +{ci.message_index_length}) after the chunk")
            length = struct.unpack_from("<Q", data, offset + 1)[0]
            mi = record_at(path, data, offset, 9 + length, MessageIndex)
            if mi.channel_id != channel_id:
                fail(path, f"{where}: message index at {offset} is for channel {mi.channel_id}, not {channel_id}")
            for log_time, msg_offset in mi.records:
                if messages.get(msg_offset) != (channel_id, log_time):
                    fail(path, f"{where}: message index entry ({log_time}, {msg_offset}) of channel {channel_id} "
                               f"does not point at such a message")
                if msg_offset in indexed:
                    fail(path, f"{where}: message at chunk offset {msg_offset} indexed twice")
                indexed[msg_offset] = channel_id
        if set(indexed) != set(messages):
            fail(path, f"{where}: {len(messages)} messages, {len(indexed)} indexed")


def read_streaming(path):
    """Total message count through the non-seeking reader, which also checks the data-section CRC."""
    with open(path, "rb") as f:
        return sum(1 for _ in NonSeekingReader(f, validate_crcs=True).iter_messages())


def main():
    if len(sys.argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    path = sys.argv[1]
    try:
        summary, counts, per_channel, times = read_seeking(path)
        check_statistics(path, summary, per_channel, times)
        check_indexes(path, summary)
        streamed = read_streaming(path)
    except SystemExit:
        raise
    except Exception as e:  # any failure of the independent reader is a failure of our writer
        fail(path, f"{type(e).__name__}: {e}")
    if streamed != len(times):
        fail(path, f"streaming reader read {streamed} messages, seeking reader {len(times)}")
    print(json.dumps(dict(sorted(counts.items()))))
    return 0


if __name__ == "__main__":
    sys.exit(main())
