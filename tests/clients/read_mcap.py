"""Read arthro's MCAP run logs with the official `mcap` Python package.

Usage: read_mcap.py FOXGLOVE_SCHEMA_DIR FILE.mcap...

For every file: read it twice, through the index (`make_reader` on a
seekable file, CRCs validated) and as a plain record stream
(`StreamReader`), and check that both see the same messages, that the
summary's message count agrees, that every message is strict JSON (no NaN
or Infinity) and validates against the JSON schema its channel declares,
and that every `foxglove.*` message also validates against Foxglove's
published schema of that name (FOXGLOVE_SCHEMA_DIR/<Name>.json). A
`foxglove.Grid` must carry exactly `row_stride` bytes per row in `data`.

Prints one JSON object: {file: {"messages": n, "topics": {topic: n},
"schemas": {name: encoding}, "foxglove": {name: n validated}}}. Exits
non-zero with the reason on the first failure.
"""

import base64
import json
import os
import sys

import jsonschema
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader


def strict_json(data, where):
    def reject(token):
        raise ValueError(f"{where}: non-standard JSON constant {token}")

    return json.loads(data.decode("utf-8"), parse_constant=reject)


def validator(schema, where):
    cls = jsonschema.validators.validator_for(schema)
    try:
        cls.check_schema(schema)
    except jsonschema.SchemaError as e:
        raise ValueError(f"{where}: not a valid JSON schema: {e.message}")
    return cls(schema)


def check_grid(msg, where):
    data = base64.b64decode(msg["data"], validate=True)
    stride = msg["row_stride"]
    if stride <= 0 or len(data) % stride != 0:
        raise ValueError(f"{where}: {len(data)} data bytes, row_stride {stride}")
    if msg["cell_stride"] * msg["column_count"] > stride:
        raise ValueError(f"{where}: columns overrun row_stride")


def read(path, foxglove_dir, official):
    out = {"messages": 0, "topics": {}, "schemas": {}, "foxglove": {}}
    own = {}
    indexed = []
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            where = f"{path}: {channel.topic} message {message.sequence}"
            if schema is None:
                raise ValueError(f"{where}: channel without a schema")
            if schema.encoding != "jsonschema" or channel.message_encoding != "json":
                raise ValueError(
                    f"{where}: encodings {schema.encoding}/{channel.message_encoding}"
                )
            out["schemas"][schema.name] = schema.encoding
            if schema.id not in own:
                own[schema.id] = validator(
                    strict_json(schema.data, f"{path}: schema {schema.name}"),
                    f"{path}: schema {schema.name}",
                )
            msg = strict_json(message.data, where)
            errors = sorted(own[schema.id].iter_errors(msg), key=str)
            if errors:
                raise ValueError(f"{where}: fails its channel schema: {errors[0].message}")
            if schema.name.startswith("foxglove."):
                name = schema.name.split(".", 1)[1]
                if name not in official:
                    file = os.path.join(foxglove_dir, name + ".json")
                    if not os.path.exists(file):
                        raise ValueError(f"{where}: no published schema {file}")
                    with open(file, "rb") as s:
                        official[name] = validator(strict_json(s.read(), file), file)
                errors = sorted(official[name].iter_errors(msg), key=str)
                if errors:
                    e = errors[0]
                    raise ValueError(
                        f"{where}: fails Foxglove's {schema.name} at "
                        f"{'/'.join(map(str, e.absolute_path))}: {e.message}"
                    )
                if name == "Grid":
                    check_grid(msg, where)
                out["foxglove"][schema.name] = out["foxglove"].get(schema.name, 0) + 1
            out["messages"] += 1
            out["topics"][channel.topic] = out["topics"].get(channel.topic, 0) + 1
            indexed.append((channel.topic, message.log_time, message.data))
    if summary is None or summary.statistics is None:
        raise ValueError(f"{path}: no summary statistics")
    if summary.statistics.message_count != out["messages"]:
        raise ValueError(
            f"{path}: statistics say {summary.statistics.message_count} messages, "
            f"the index gave {out['messages']}"
        )
    with open(path, "rb") as f:
        channels = {}
        streamed = []
        for record in StreamReader(f, validate_crcs=True).records:
            if type(record).__name__ == "Channel":
                channels[record.id] = record.topic
            elif isinstance(record, Message):
                streamed.append((channels[record.channel_id], record.log_time, record.data))
    key = lambda m: (m[0], m[1], m[2])
    if sorted(streamed, key=key) != sorted(indexed, key=key):
        raise ValueError(f"{path}: the record stream and the index disagree")
    return out


def main():
    if len(sys.argv) < 3:
        sys.exit("usage: read_mcap.py FOXGLOVE_SCHEMA_DIR FILE.mcap...")
    foxglove_dir, files = sys.argv[1], sys.argv[2:]
    official = {}
    result = {}
    try:
        for path in files:
            result[path] = read(path, foxglove_dir, official)
    except Exception as e:  # report any failure as one line for the Rust test
        sys.exit(f"error: {type(e).__name__}: {e}")
    print(json.dumps(result, sort_keys=True))


main()
