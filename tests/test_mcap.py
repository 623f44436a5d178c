"""drive.mcap: read back with the mcap reader, messages decoded from the schemas the file
carries (protobuf descriptors), checked against result.json and the recording."""

from __future__ import annotations

import gzip
import json
import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.reader import make_reader

from hybrid_planner.cli import main
from hybrid_planner.sim.recording import Recording
from hybrid_planner.viz.mcap import TOPICS, topic_counts

from ._paths import ROOT

FIG10 = ROOT / "examples" / "fig10_unstructured.yaml"
CROSSING = ROOT / "examples" / "suite" / "crossing.yaml"
SCHEMAS = {"/tf": "foxglove.FrameTransform", "/lidar": "foxglove.PointCloud",
           "/plan/current_path": "foxglove.PosesInFrame", "/plan/poses": "foxglove.PosesInFrame",
           "/plan/events": "foxglove.Log", "/behaviour": "foxglove.Log",
           "/ego/state": "hybrid_planner.EgoState"}


class _Decoder:
    """Protobuf classes built from the FileDescriptorSet stored in each MCAP schema."""

    def __init__(self) -> None:
        self.cache: dict[int, Any] = {}

    def __call__(self, schema: Any, data: bytes) -> Any:
        if schema.encoding == "jsonschema":
            return json.loads(data)
        if schema.id not in self.cache:
            pool = descriptor_pool.DescriptorPool()
            for f in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
                pool.Add(f)
            desc = pool.FindMessageTypeByName(schema.name)
            self.cache[schema.id] = message_factory.MessageFactory(pool).GetPrototype(desc)
        return self.cache[schema.id].FromString(data)


def _messages(path: Path, topic: str) -> list[tuple[int, Any]]:
    decode = _Decoder()
    with open(path, "rb") as fh:
        return [(msg.log_time, decode(schema, msg.data))
                for schema, _, msg in make_reader(fh).iter_messages(topics=[topic])]


@pytest.fixture(scope="module")
def drive(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("mcap")
    assert main(["simulate", str(FIG10), "--out", str(out), "--no-animation", "--mcap"]) == 0
    return out


def test_topics_schemas_and_counts(drive: Path) -> None:
    result = json.loads((drive / "result.json").read_text())
    rec = Recording.load(drive / "recording.json.gz")
    counts = topic_counts(drive / "drive.mcap")
    assert set(counts) == set(TOPICS)
    for topic, (schema, _) in counts.items():
        assert schema == SCHEMAS.get(topic, "foxglove.SceneUpdate"), topic
    n_states = len(result["agents"][0]["states"])
    n_sensed = sum(f.sensed for f in rec.frames)
    assert n_sensed == math.ceil((n_states - 1) / 2)  # 10 Hz sweeps, 20 Hz steps
    assert counts["/tf"][1] == n_states
    assert counts["/world/traffic"][1] == n_states
    assert counts["/ego/state"][1] == n_states - 1
    for topic in ("/lidar", "/perception/detections", "/perception/tracks"):
        assert counts[topic][1] == n_sensed, topic
    assert counts["/plan/events"][1] == result["replans"]
    assert counts["/plan/poses"][1] == sum(p.status == "FOUND" for p in rec.plans)
    assert counts["/plan/current_path"][1] == len(rec.paths)
    assert counts["/world/static"][1] == counts["/world/ego"][1] == 1


def test_timestamps_are_simulated_time_and_poses_match(drive: Path) -> None:
    result = json.loads((drive / "result.json").read_text())
    states = np.asarray(result["agents"][0]["states"])
    tf = _messages(drive / "drive.mcap", "/tf")
    assert [t for t, _ in tf] == [round(t * 1e9) for t in states[:, 0]]
    for (log_time, m), row in zip(tf, states, strict=True):
        assert m.timestamp.seconds * 10**9 + m.timestamp.nanos == pytest.approx(log_time, abs=2)
        assert (m.parent_frame_id, m.child_frame_id) == ("map", "ego")
        assert (m.translation.x, m.translation.y) == pytest.approx((row[1], row[2]), abs=1e-9)
        yaw = 2 * math.atan2(m.rotation.z, m.rotation.w)
        assert math.remainder(yaw - row[3], 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
    state = _messages(drive / "drive.mcap", "/ego/state")
    assert [v["speed_mps"] for _, v in state] == pytest.approx(list(states[:-1, 4]), abs=1e-6)


def test_point_clouds_hold_the_recorded_returns(drive: Path) -> None:
    with gzip.open(drive / "recording.json.gz", "rt") as fh:
        recorded = json.load(fh)
    scans, steps = recorded["scans"], recorded["steps"]
    clouds = _messages(drive / "drive.mcap", "/lidar")
    assert len(clouds) == len(scans)
    for (t, m), scan in zip(clouds, scans, strict=True):
        assert t == round(steps[scan["step"]][0] * 1e9)  # the sweep's simulated time
        assert [f.name for f in m.fields] == ["x", "y", "z"] and m.point_stride == 12
        xyz = np.frombuffer(m.data, dtype=np.float32).reshape(-1, 3)
        pts = np.asarray(scan["points"], dtype=float).reshape(-1, 2)
        np.testing.assert_allclose(xyz[:, :2], pts, atol=2e-3)
    # a crossing vehicle is tracked as moving, with its id and speed in the metadata
    tracks = _messages(drive / "drive.mcap", "/perception/tracks")
    speeds = [float(kv.value) for _, m in tracks for e in m.entities for kv in e.metadata
              if kv.key == "speed_mps"]
    assert max(speeds) > 0.5


def test_export_from_the_saved_result_is_the_same_log(drive: Path, tmp_path: Path) -> None:
    out = tmp_path / "again.mcap"
    assert main(["export", str(drive / "result.json"), "--scenario", str(FIG10),
                 "--mcap", str(out)]) == 0
    full, again = topic_counts(drive / "drive.mcap"), topic_counts(out)
    assert again == full
    assert [t for t, _ in _messages(out, "/lidar")] == [t for t, _ in
                                                        _messages(drive / "drive.mcap", "/lidar")]


def test_export_without_recording_keeps_the_world(drive: Path, tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    shutil.copy(drive / "result.json", tmp_path / "result.json")
    out = tmp_path / "bare.mcap"
    assert main(["export", str(tmp_path / "result.json"), "--scenario", str(FIG10),
                 "--mcap", str(out)]) == 0
    assert "recording.json.gz: not found" in capsys.readouterr().err
    counts = topic_counts(out)
    n_states = len(json.loads((drive / "result.json").read_text())["agents"][0]["states"])
    assert counts["/tf"][1] == n_states
    assert counts.get("/lidar", ("", 0))[1] == 0


@pytest.mark.parametrize("case", ["no-agents", "bad-json", "other-scenario", "short-recording",
                                  "out-is-a-folder"])
def test_export_bad_input_is_one_line_exit_2(case: str, drive: Path, tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    result = json.loads((drive / "result.json").read_text())
    res = tmp_path / "result.json"
    scenario = FIG10
    args: list[str] = []
    if case == "no-agents":
        del result["agents"]
        res.write_text(json.dumps(result))
        needle = "agents: missing"
    elif case == "bad-json":
        res.write_text("{not json")
        needle = "not a result file"
    elif case == "other-scenario":
        res.write_text(json.dumps(result))
        scenario = CROSSING
        needle = "scenario: is"
    elif case == "out-is-a-folder":
        res.write_text(json.dumps(result))
        (tmp_path / "x.mcap").mkdir()
        args = ["--recording", str(drive / "recording.json.gz")]
        needle = "x.mcap: --mcap: cannot write"
    else:
        res.write_text(json.dumps(result))
        rec = Recording.load(drive / "recording.json.gz")
        rec.frames, rec.path_index = rec.frames[:5], rec.path_index[:5]
        rec.save(tmp_path / "short.json.gz")
        args = ["--recording", str(tmp_path / "short.json.gz")]
        needle = "another drive?"
    code = main(["export", str(res), "--scenario", str(scenario), "--mcap",
                 str(tmp_path / "x.mcap"), *args])
    err = capsys.readouterr().err
    assert code == 2
    assert needle in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_the_documented_layout_is_the_generated_one() -> None:
    from hybrid_planner.viz.mcap import foxglove_layout

    doc = (ROOT / "docs" / "foxglove_layout.json").read_text(encoding="utf-8")
    assert doc == foxglove_layout()
    layout = json.loads(doc)
    text = json.dumps(layout)
    for topic in ("/ego/state.speed_mps", "/ego/state.steer_deg", "/ego/state.lateral_error_m",
                  "/behaviour", "/plan/events", "/lidar", "/perception/tracks"):
        assert topic in text, topic
