#!/usr/bin/env python3
"""Reads a tumble trajectory with the official `mcap` package and checks it against the run.

    read_mcap.py TRAJECTORY.mcap TIMESERIES.csv [--truncated]

Checks, and exits non-zero with a message on the first failure:
- every message is read; a complete file also reads through its index (summary counts agree);
  with --truncated the file may end in an unreadable tail: reading stops there and what came
  before is checked;
- /observables messages validate against their JSON schema (stored in the file) and equal the
  timeseries.csv row of the same step, number for number (a non-finite CSV value is absent);
- /scene messages validate against the official foxglove.SceneUpdate JSON schema (stored in the
  file) and draw the particles where /state says they are;
- /state messages decode (layout in docs/mcap.md) into numpy arrays whose step, time and strain
  equal the CSV's;
- the resolved scene is stored (metadata tumble.scene, attachment scene.resolved.ron).

Prints a JSON report (counts, last step and strain, complete or not) on stdout.
"""

import csv
import json
import math
import struct
import sys

import jsonschema
import numpy as np
from mcap.reader import make_reader
from mcap.records import Attachment, Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

HEADER = struct.Struct("<4sHBBIBBBBQddd3d")  # 72 bytes, see docs/mcap.md


def decode_state(data):
    """One /state message as a dict of numpy arrays (particle-major)."""
    magic, version, dim, shape, n, q, w, s, _, step, time, strain, le, *sides = HEADER.unpack_from(data)
    assert magic == b"TMBS" and version == 1, (magic, version)
    at = HEADER.size
    out = dict(dim=dim, shape=shape, n=n, step=step, time=time, strain=strain,
               le_offset=le, sides=np.array(sides))
    for name, width in [("position", dim), ("orientation", q), ("velocity", dim),
                        ("angular_velocity", w), ("size", s)]:
        out[name] = np.frombuffer(data, dtype="<f8", count=n * width, offset=at).reshape(n, width)
        at += 8 * n * width
    out["species"] = np.frombuffer(data, dtype=np.uint8, count=n, offset=at)
    assert at + n == len(data), "state message length does not match its header"
    return out


def read_linear(path, allow_truncated):
    """Every record in file order; stops at an unreadable tail if allowed."""
    schemas, channels, messages, metadata, attachments = {}, {}, [], {}, {}
    complete, error = False, None
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, validate_crcs=True).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    messages.append((channels[record.channel_id].topic, record))
                elif isinstance(record, Metadata):
                    metadata[record.name] = record.metadata
                elif isinstance(record, Attachment):
                    attachments[record.name] = record.data
                elif isinstance(record, Footer):
                    complete = True
        except Exception as e:  # the truncated tail: a placeholder chunk length, a short read
            if not allow_truncated:
                raise
            error = f"{type(e).__name__}: {e}"
    return schemas, channels, messages, metadata, attachments, complete, error


def read_csv(path):
    """Rows by step; a partial last line (a killed run's buffer) is dropped."""
    rows = {}
    with open(path, newline="") as f:
        text = f.read()
    lines = text.splitlines()
    if lines and not text.endswith("\n"):
        lines = lines[:-1]
    reader = csv.reader(lines)
    header = next(reader)
    for r in reader:
        if len(r) != len(header):
            continue
        rows[int(r[0])] = dict(zip(header, r))
    return header, rows


def fail(msg):
    print(f"read_mcap.py: {msg}", file=sys.stderr)
    sys.exit(1)


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    truncated = "--truncated" in sys.argv
    if len(args) != 2:
        fail(__doc__)
    path, csv_path = args
    schemas, channels, messages, metadata, attachments, complete, error = read_linear(path, truncated)
    if not truncated and not complete:
        fail("the file has no footer")

    by_topic = {}
    for topic, m in messages:
        by_topic.setdefault(topic, []).append(m)
    schema_of = {c.topic: schemas[c.schema_id] for c in channels.values() if c.schema_id}

    if complete:
        # The indexed path Foxglove and most tools use must see the same messages.
        with open(path, "rb") as f:
            reader = make_reader(f)
            stats = reader.get_summary().statistics
            indexed = sum(1 for _ in reader.iter_messages())
        if indexed != len(messages) or stats.message_count != len(messages):
            fail(f"linear read {len(messages)} messages, index {indexed}, statistics {stats.message_count}")

    if "tumble.scene" not in metadata or "ron" not in metadata["tumble.scene"]:
        fail("metadata tumble.scene with the resolved scene is missing")
    if attachments.get("scene.resolved.ron", b"").decode() != metadata["tumble.scene"]["ron"]:
        fail("attachment scene.resolved.ron differs from the metadata's scene")

    header, rows = read_csv(csv_path)

    # Observables: schema-valid, equal to the CSV row of the same step.
    obs_schema = json.loads(schema_of["/observables"].data)
    obs_validator = jsonschema.Draft202012Validator(obs_schema)
    compared = 0
    for m in by_topic.get("/observables", []):
        v = json.loads(m.data)
        obs_validator.validate(v)
        row = rows.get(v["step"])
        if row is None:
            continue  # a killed run's CSV buffer may hold fewer rows than the MCAP
        for name in header:
            x = float(row[name])
            if math.isfinite(x):
                if name not in v or float(v[name]) != x:
                    fail(f"step {v['step']}: {name} is {v.get(name)} in the MCAP, {row[name]} in the CSV")
            elif name in v:
                fail(f"step {v['step']}: {name} is {v[name]} in the MCAP but not finite in the CSV")
        if m.log_time != round(float(row["time"]) * 1e9):
            fail(f"step {v['step']}: log time {m.log_time} is not the simulated time in ns")
        compared += 1
    if by_topic.get("/observables") and compared == 0:
        fail("no observables message matched a CSV row")

    # State: decode every frame; time and strain as in the CSV.
    frames = [decode_state(m.data) for m in by_topic.get("/state", [])]
    for fr in frames:
        if fr["dim"] == 2:
            theta, ax = fr["orientation"][:, 0], fr["orientation"][:, 1:3]
            if not np.allclose(ax, np.stack([np.cos(theta), np.sin(theta)], axis=1), atol=1e-9):
                fail(f"step {fr['step']}: orientation axis and angle disagree")
        half = fr["sides"][: fr["dim"]] / 2
        if np.any(np.abs(fr["position"]) > half * (1 + 1e-9)):
            fail(f"step {fr['step']}: a position lies outside the box")
        row = rows.get(fr["step"])
        if row is not None and (float(row["time"]) != fr["time"] or float(row["strain"]) != fr["strain"]):
            fail(f"step {fr['step']}: state time/strain differ from the CSV")

    # Scene: schema-valid (a few frames: validation is slow in Python), consistent with state.
    scene_validator = jsonschema.Draft202012Validator(json.loads(schema_of["/scene"].data))
    scenes = by_topic.get("/scene", [])
    pick = sorted({0, len(scenes) // 2, len(scenes) - 1}) if scenes else []
    for k in pick:
        upd = json.loads(scenes[k].data)
        errors = sorted(scene_validator.iter_errors(upd), key=str)
        if errors:
            fail(f"/scene message {k} does not validate: {errors[0].message} at {list(errors[0].absolute_path)}")
        fr = frames[k]
        particles = next(e for e in upd["entities"] if e["id"] == "particles")
        if fr["shape"] == 1:  # spherocylinders: a cylinder per particle of spine length > 0
            centres = np.array([[c["pose"]["position"][a] for a in "xyz"] for c in particles["cylinders"]])
            expected = fr["position"][fr["size"][:, 1] > 0]
        else:
            centres = np.array([[c["pose"]["position"][a] for a in "xyz"] for c in particles["spheres"]])
            expected = fr["position"]
        if not np.allclose(centres[:, : fr["dim"]], expected, rtol=0, atol=0.5e-4 + 1e-12):
            fail(f"/scene message {k}: particles are not drawn where /state puts them")
        sec, nsec = particles["timestamp"]["sec"], particles["timestamp"]["nsec"]
        if sec * 1_000_000_000 + nsec != scenes[k].log_time:
            fail(f"/scene message {k}: entity timestamp differs from the log time")

    report = {
        "complete": complete,
        "error": error,
        "messages": {t: len(ms) for t, ms in sorted(by_topic.items())},
        "observables_compared": compared,
        "frames": len(frames),
        "last_step": frames[-1]["step"] if frames else None,
        "last_strain": frames[-1]["strain"] if frames else None,
        "particles": frames[-1]["n"] if frames else None,
        "scene": metadata["tumble.scene"].get("name"),
        "outcome": metadata.get("tumble.outcome", {}).get("status"),
        "scenes_validated": len(pick),
    }
    print(json.dumps(report))


if __name__ == "__main__":
    main()
