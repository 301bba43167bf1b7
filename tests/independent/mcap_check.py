"""Reads an `acquire` log with the official MCAP Python library and prints a JSON summary.

Usage: mcap_check.py FILE.mcap            (a finished file: summary, every message decoded)
       mcap_check.py --linear FILE        (any file, also cut off: linear scan)

Every message's schema must be a JSON Schema object, and every message must be JSON that
has each property its schema names. The channels with Foxglove's own schemas (foxglove.*)
must carry the schema Foxglove publishes, byte for byte (the copies under
crates/log/schemas/foxglove, see SOURCE.md there), and every message on them must validate
against it (jsonschema). The summary counts messages per topic.
"""
import json
import pathlib
import sys

import jsonschema
from mcap.reader import NonSeekingReader, make_reader

PUBLISHED = pathlib.Path(__file__).resolve().parents[2] / "crates/log/schemas/foxglove"
VALIDATORS = {}


def foxglove_validator(schema, problems):
    """The validator of a foxglove.* schema, after checking it is the published one."""
    if schema.id not in VALIDATORS:
        published = PUBLISHED / (schema.name.removeprefix("foxglove.") + ".json")
        if not published.exists() or published.read_bytes() != bytes(schema.data):
            problems.append(f"{schema.name}: not the schema Foxglove publishes")
        js = json.loads(schema.data)
        VALIDATORS[schema.id] = jsonschema.validators.validator_for(js)(js)
    return VALIDATORS[schema.id]


def check(schema, channel, message, problems):
    if schema is None or schema.encoding != "jsonschema":
        problems.append(f"{channel.topic}: schema encoding {getattr(schema, 'encoding', None)}")
        return
    js = json.loads(schema.data)
    if js.get("type") != "object":
        problems.append(f"{channel.topic}: schema is not an object")
    data = json.loads(message.data)
    if schema.name.startswith("foxglove."):
        for e in foxglove_validator(schema, problems).iter_errors(data):
            problems.append(f"{channel.topic}: {e.message} at {list(e.absolute_path)}")
        return
    missing = [k for k in js.get("properties", {}) if k not in data]
    if missing:
        problems.append(f"{channel.topic}: message lacks {missing}")


def main():
    linear = sys.argv[1] == "--linear"
    path = sys.argv[-1]
    counts, problems, points = {}, [], []
    with open(path, "rb") as f:
        if linear:
            reader = NonSeekingReader(f, validate_crcs=True)
            it = reader.iter_messages(log_time_order=False)
            out = {"metadata": [], "attachments": []}
        else:
            reader = make_reader(f)
            summary = reader.get_summary()
            it = reader.iter_messages()
            out = {
                "metadata": sorted(m.name for m in reader.iter_metadata()),
                "attachments": sorted(a.name for a in reader.iter_attachments()),
                "schemas": sorted(s.name for s in summary.schemas.values()),
                "channels": sorted(c.topic for c in summary.channels.values()),
                "statistics_messages": summary.statistics.message_count,
            }
        try:
            for schema, channel, message in it:
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
                check(schema, channel, message, problems)
                if channel.topic == "/sync/point":
                    points.append(json.loads(message.data)["index"])
        except Exception as e:  # a cut-off file ends with an error after its last chunk
            out["ended_with"] = type(e).__name__
    out.update({"counts": counts, "problems": problems[:10], "point_indices": points})
    print(json.dumps(out))


if __name__ == "__main__":
    main()
