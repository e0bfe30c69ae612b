"""Read a floe robot's scans through its Zenoh bridge, in plain Python.

    pip install "eclipse-zenoh==1.10.*"
    python3 zenoh_scan.py --connect tcp/ROBOT:7447 --ns default --count 5

A sample on `floe/<ns>/scan` is the `floe::LaserScan::v1` struct's 1,480 bytes,
little-endian (docs/NETWORK.md has every type's layout): the 24-byte header (seq,
stamp_ns, origin_stamp_ns: u64), angle_min, angle_increment, range_min, range_max (f32),
then 360 ranges (f32; +inf where a beam has no return). The type name is the encoding's
schema, so a payload of another type or version is refused here too.
"""

import argparse
import json
import math
import queue
import struct
import sys

import zenoh

SCAN_TYPE = "floe::LaserScan::v1"
SCAN_SIZE = 1480


def decode_scan(payload: bytes) -> dict:
    """The fields of one scan, from its bytes."""
    if len(payload) != SCAN_SIZE:
        raise ValueError(f"a scan has {SCAN_SIZE} bytes, got {len(payload)}")
    seq, stamp_ns, origin_stamp_ns = struct.unpack_from("<3Q", payload, 0)
    angle_min, angle_increment, range_min, range_max = struct.unpack_from("<4f", payload, 24)
    ranges = struct.unpack_from("<360f", payload, 40)
    return {
        "seq": seq,
        "stamp_ns": stamp_ns,
        "angle_min": angle_min,
        "angle_increment": angle_increment,
        "range_min": range_min,
        "range_max": range_max,
        "ranges": ranges,
    }


def range_at(scan: dict, bearing_rad: float) -> float:
    """The range of the beam nearest `bearing_rad` (robot frame, 0 = straight ahead)."""
    i = round((bearing_rad - scan["angle_min"]) / scan["angle_increment"])
    return scan["ranges"][i % len(scan["ranges"])]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--connect", required=True, help="the bridge, e.g. tcp/robot:7447")
    parser.add_argument("--ns", default="default", help="the robot's namespace")
    parser.add_argument("--count", type=int, default=5, help="scans to print")
    parser.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for a scan")
    args = parser.parse_args()

    config = zenoh.Config()
    config.insert_json5("mode", '"client"')
    config.insert_json5("connect/endpoints", json.dumps([args.connect]))
    arrived: "queue.Queue[zenoh.Sample]" = queue.Queue()
    with zenoh.open(config) as session:
        # keep the subscriber: it lives as long as this name
        subscriber = session.declare_subscriber(f"floe/{args.ns}/scan", arrived.put)
        printed = 0
        while printed < args.count:
            try:
                sample = arrived.get(timeout=args.timeout)
            except queue.Empty:
                print(f"no scan of namespace {args.ns} within {args.timeout} s", file=sys.stderr)
                return 1
            encoding = str(sample.encoding)
            if not encoding.endswith(";" + SCAN_TYPE):
                print(f"refused: {encoding} is not {SCAN_TYPE}", file=sys.stderr)
                continue
            scan = decode_scan(sample.payload.to_bytes())
            returns = sum(1 for r in scan["ranges"] if math.isfinite(r))
            print(
                f"scan {scan['seq']}: {range_at(scan, 0.0):.2f} m straight ahead, "
                f"{returns} of 360 beams returned"
            )
            printed += 1
        subscriber.undeclare()
    return 0


if __name__ == "__main__":
    sys.exit(main())
