#!/usr/bin/env python3
"""The largest message per channel in lcm-logger files (runs/<name>/lcm.log, a bulk-bus log):
one JSON line per file and channel, to choose a bus's max_message_size (docs/SECURITY.md).
  scripts/bus_sizes.py runs/<name>/lcm.log [bulk.log ...]"""
import argparse
import collections
import json
import struct
import sys


def sizes(path):
    largest, count = collections.Counter(), collections.Counter()
    with open(path, "rb") as f:
        while True:
            head = f.read(28)  # sync word, event number, utime, channel length, data length
            if len(head) < 28:
                break
            sync, _, _, channel_len, data_len = struct.unpack(">IqqII", head)
            if sync != 0xEDA1DA01:
                sys.exit(f"bus_sizes: {path}: not an LCM log (bad sync word)")
            channel = f.read(channel_len).decode("utf-8", "replace")
            f.seek(data_len, 1)
            largest[channel] = max(largest[channel], data_len)
            count[channel] += 1
    return largest, count


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("logs", nargs="+")
    for path in ap.parse_args().logs:
        largest, count = sizes(path)
        for ch in sorted(largest):
            print(json.dumps({"bench": "bus_sizes", "log": path, "channel": ch,
                              "max_bytes": largest[ch], "messages": count[ch]}))


if __name__ == "__main__":
    main()
