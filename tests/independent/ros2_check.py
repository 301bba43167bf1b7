"""Reads a ROS 2 bag (MCAP) with the official MCAP ROS 2 decoder (mcap-ros2-support) and
prints a JSON summary: the header profile, each channel's schema name and encodings,
message counts per topic, the first decoded JointState and Float64, the static frames of
/tf_static, the length of /robot_description's text and whether it parses as XML, and the
names of the file's metadata records."""
import xml.etree.ElementTree as ElementTree
import json
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def main():
    with open(sys.argv[1], "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        out = {
            "profile": reader.get_header().profile,
            "channels": {
                c.topic: {
                    "schema": summary.schemas[c.schema_id].name,
                    "schema_encoding": summary.schemas[c.schema_id].encoding,
                    "message_encoding": c.message_encoding,
                }
                for c in summary.channels.values()
            },
            "counts": {},
        }
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            out["counts"][channel.topic] = out["counts"].get(channel.topic, 0) + 1
            if schema.name == "sensor_msgs/msg/JointState" and "joint_state" not in out:
                out["joint_state"] = {
                    "stamp_ns": decoded.header.stamp.sec * 1_000_000_000 + decoded.header.stamp.nanosec,
                    "name": list(decoded.name),
                    "position": list(decoded.position),
                }
            if schema.name == "std_msgs/msg/Float64" and "length_m" not in out:
                out["length_m"] = decoded.data
            if schema.name == "tf2_msgs/msg/TFMessage":
                out["tf_static"] = [
                    {
                        "parent": t.header.frame_id,
                        "child": t.child_frame_id,
                        "translation": [t.transform.translation.x, t.transform.translation.y, t.transform.translation.z],
                        "rotation": [t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z, t.transform.rotation.w],
                    }
                    for t in decoded.transforms
                ]
            if channel.topic == "/robot_description":
                ElementTree.fromstring(decoded.data)
                out["robot_description_chars"] = len(decoded.data)
        out["metadata"] = [m.name for m in reader.iter_metadata()]
    print(json.dumps(out))


if __name__ == "__main__":
    main()
