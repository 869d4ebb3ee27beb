#!/usr/bin/env python3
"""Write the repository's slim copies of the reference golden files.

    python3 testdata/golden/slim.py SRC_DIR [OUT_DIR]

SRC_DIR holds the full `rgf-fabrics-golden/1` files (golden_free.json, golden_obst2.json,
golden_obst5_orient.json, 3-6 MB each); OUT_DIR defaults to this script's folder. Kept: the
whole `format`, `config` and `stats`, every sample and every rollout; dropped: the fields
`rgf_controller::golden::Golden` does not read — per sample everything but q, qdot, goal,
obstacles, qddot, qddot_lu and cutoff (so the `debug` internals, fk, qddot_raw, ...), per
rollout record everything but k, q and qdot. Numbers are written back with Python's
shortest round-trip repr, i.e. as the same decimal strings the reference wrote.
"""
import json
import os
import sys

FILES = ["golden_free.json", "golden_obst2.json", "golden_obst5_orient.json"]
SAMPLE_KEYS = ["q", "qdot", "goal", "obstacles", "qddot", "qddot_lu", "cutoff"]
RECORD_KEYS = ["k", "q", "qdot"]


def slim(doc):
    doc["samples"] = [{k: s[k] for k in SAMPLE_KEYS} for s in doc["samples"]]
    for r in doc["rollouts"]:
        r["records"] = [{k: rec[k] for k in RECORD_KEYS} for rec in r["records"]]
    return doc


def main():
    if len(sys.argv) not in (2, 3):
        sys.exit(__doc__)
    src = sys.argv[1]
    out = sys.argv[2] if len(sys.argv) == 3 else os.path.dirname(os.path.abspath(__file__))
    for name in FILES:
        with open(os.path.join(src, name)) as f:
            doc = slim(json.load(f))
        with open(os.path.join(out, name), "w") as f:
            json.dump(doc, f, separators=(",", ":"))
            f.write("\n")
        print(f"{name}: {len(doc['samples'])} samples, {len(doc['rollouts'])} rollouts")


if __name__ == "__main__":
    main()
