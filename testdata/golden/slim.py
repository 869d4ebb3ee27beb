#!/usr/bin/env python3
"""Write the repository's slim copies of the reference golden files.

    python3 testdata/golden/slim.py SRC_DIR [OUT_DIR]

SRC_DIR holds the full `rgf-fabrics-golden/1` files (golden_free.json, golden_obst2.json,
golden_obst5_orient.json, 3-6 MB each); OUT_DIR defaults to this script's folder. Kept: the
whole `format`, `config` and `stats`, every sample and every rollout; dropped: the fields
`rgf_testkit::golden::Golden` does not read — per sample everything but q, qdot, goal,
obstacles, qddot, qddot_lu and cutoff (so the `debug` internals, fk, qddot_raw, ...), per
rollout record everything but k, q and qdot. Numbers are written back with Python's
shortest round-trip repr, i.e. as the same decimal strings the reference wrote.

It also writes golden_small.json, the few-sample file the load-refusal tests edit
(tests/tests/refused_at_load.rs): golden_free's format and config, its first 3 samples and its
first rollout cut to 40 steps (5 records), without `stats` and without the rollout's summary
fields, which describe the whole 1500-step rollout.
"""
import json
import os
import sys

FILES = ["golden_free.json", "golden_obst2.json", "golden_obst5_orient.json"]
SAMPLE_KEYS = ["q", "qdot", "goal", "obstacles", "qddot", "qddot_lu", "cutoff"]
RECORD_KEYS = ["k", "q", "qdot"]
SMALL = "golden_small.json"
SMALL_SAMPLES = 3
SMALL_STEPS = 40
ROLLOUT_SUMMARY_KEYS = [
    "first_step_action_zeroed",
    "n_steps_action_zeroed",
    "final_tool_goal_error",
    "min_leaf_x_over_records",
    "max_norm_qddot_over_records",
]


def slim(doc):
    doc["samples"] = [{k: s[k] for k in SAMPLE_KEYS} for s in doc["samples"]]
    for r in doc["rollouts"]:
        r["records"] = [{k: rec[k] for k in RECORD_KEYS} for rec in r["records"]]
    return doc


def small(free):
    """golden_small.json from the slimmed golden_free.json."""
    r = {k: v for k, v in free["rollouts"][0].items() if k not in ROLLOUT_SUMMARY_KEYS}
    r["steps"] = SMALL_STEPS
    r["records"] = [rec for rec in r["records"] if rec["k"] < SMALL_STEPS + 1]
    r["note"] = (
        f"regular rollout, first {SMALL_STEPS} steps (trimmed from testdata/golden/golden_free.json)"
    )
    return {
        "format": free["format"],
        "config": free["config"],
        "samples": free["samples"][:SMALL_SAMPLES],
        "rollouts": [r],
    }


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
        if name == "golden_free.json":
            with open(os.path.join(out, SMALL), "w") as f:
                json.dump(small(doc), f, indent=0)
            print(f"{SMALL}: {SMALL_SAMPLES} samples, 1 rollout of {SMALL_STEPS} steps")


if __name__ == "__main__":
    main()
