"""Reads an rgf-sim recording with Foxglove's own MCAP reader (PyPI `mcap`) and ROS 2 decoder
(`mcap-ros2-support`, which parses the ros2msg schemas in the file and decodes CDR), the
libraries Foxglove's tooling is built on. Checks what a Foxglove replay needs and prints one
JSON line of what it decoded, for the Rust test to compare with the run it recorded.

usage: python3 check_mcap.py FILE.mcap
"""

import json
import math
import sys
from collections import defaultdict

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def main(path):
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None, "no summary section (Foxglove seeks with it)"
        schemas = {s.name: s.encoding for s in summary.schemas.values()}
        for name, enc in schemas.items():
            assert enc == "ros2msg", f"schema {name}: encoding {enc}"
        topics = {}
        for c in summary.channels.values():
            assert c.message_encoding == "cdr", f"{c.topic}: {c.message_encoding}"
            topics[c.topic] = summary.schemas[c.schema_id].name
        counts = defaultdict(int)
        last_time = {}
        last = {}
        first = {}
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            t = channel.topic
            counts[t] += 1
            assert message.log_time >= last_time.get(t, 0), f"{t}: log time goes back"
            last_time[t] = message.log_time
            if schema.name == "visualization_msgs/msg/MarkerArray":
                for m in decoded.markers:
                    stamp = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                    assert stamp == message.log_time, f"{t}: marker stamp {stamp} != {message.log_time}"
                    assert m.header.frame_id == "world"
                value = {"markers": len(decoded.markers), "ns": sorted({m.ns for m in decoded.markers})}
            else:
                stamp = decoded.header.stamp.sec * 10**9 + decoded.header.stamp.nanosec
                assert stamp == message.log_time, f"{t}: header stamp {stamp} != {message.log_time}"
                assert decoded.header.frame_id == "world", f"{t}: frame {decoded.header.frame_id}"
                if schema.name == "sensor_msgs/msg/JointState":
                    assert len(decoded.name) == len(decoded.position) == len(decoded.velocity)
                    assert all(math.isfinite(v) for v in decoded.position + decoded.velocity)
                    value = {"name": list(decoded.name), "position": list(decoded.position)}
                else:
                    p, q = decoded.pose.position, decoded.pose.orientation
                    n = math.sqrt(q.x**2 + q.y**2 + q.z**2 + q.w**2)
                    assert abs(n - 1.0) < 1e-6, f"{t}: quaternion norm {n}"
                    value = {"position": [p.x, p.y, p.z]}
            first.setdefault(t, value)
            last[t] = value
    print(json.dumps({
        "schemas": schemas,
        "topics": topics,
        "counts": counts,
        "first": first,
        "last": last,
        "end_time_ns": max(last_time.values()),
    }))


if __name__ == "__main__":
    main(sys.argv[1])
