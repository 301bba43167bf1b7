"""Reads an `acquire` log with the official MCAP Python library and prints a JSON summary.

Usage: mcap_check.py FILE.mcap            (a finished file: summary, every message decoded)
       mcap_check.py --linear FILE        (any file, also cut off: linear scan)

Every message's schema must be a JSON Schema object, and every message must be JSON that
has each property its schema names. The summary counts messages per topic.
"""
import json
import sys

from mcap.reader import NonSeekingReader, make_reader


def check(schema, channel, message, problems):
    if schema is None or schema.encoding != "jsonschema":
        problems.append(f"{channel.topic}: schema encoding {getattr(schema, 'encoding', None)}")
        return
    js = json.loads(schema.data)
    if js.get("type") != "object":
        problems.append(f"{channel.topic}: schema is not an object")
    data = json.loads(message.data)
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
