"""The plumbing of ``benchmarks/planner.py --pythonrobotics DIR`` without PythonRobotics: a
fake checkout in tmp_path with the same file layout, module names and planner signature
records what the benchmark hands it (settings, car, obstacle points) and returns a straight
path; the benchmark must time it alternately with ours and report the ratio of the medians."""

from __future__ import annotations

import importlib.util
import math
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

import hybrid_planner as hp
from hybrid_planner.planning import warm_up

from ._paths import ROOT, data_files

PEER = data_files("peer", "[bcd]_*.yaml", at_least=3)

FAKE_CAR = '''
WB = 3.0
W = 2.0
LF = 3.3
LB = 1.0
MAX_STEER = 0.6
BUBBLE_DIST = (LF - LB) / 2.0
BUBBLE_R = 2.4
VRX = [LF, LF, -LB, -LB, LF]
VRY = [W / 2, -W / 2, -W / 2, W / 2, W / 2]


def move(x, y, yaw, distance, steer, L=WB):
    return x, y, yaw
'''

FAKE_PLANNER = '''
import math
import time

import car
from car import MAX_STEER, WB, BUBBLE_R, move

XY_GRID_RESOLUTION = 2.0
YAW_GRID_RESOLUTION = math.radians(15.0)
N_STEER = 20
show_animation = True
CALLS = []


class Path:
    def __init__(self, x_list, y_list, yaw_list):
        self.x_list, self.y_list, self.yaw_list = x_list, y_list, yaw_list


def update_node_with_analytic_expansion(*args):
    return False, None


def hybrid_a_star_planning(start, goal, ox, oy, xy_resolution, yaw_resolution):
    CALLS.append({"N_STEER": N_STEER, "XY": XY_GRID_RESOLUTION, "xy_arg": xy_resolution,
                  "yaw_arg": yaw_resolution, "MAX_STEER": MAX_STEER,
                  "car_MAX_STEER": car.MAX_STEER, "WB": WB, "BUBBLE_R": BUBBLE_R,
                  "car": (car.WB, car.W, car.LF, car.LB, car.BUBBLE_DIST, car.BUBBLE_R),
                  "move_L": move.__defaults__[0], "animation": show_animation,
                  "start": list(start), "goal": list(goal), "ox": list(ox), "oy": list(oy)})
    for _ in range(3):
        update_node_with_analytic_expansion()
    t = time.thread_time()
    while time.thread_time() - t < 0.02:  # a slow planner
        pass
    print("path found")
    return Path([start[0], goal[0]], [start[1], goal[1]], [start[2], goal[2]])
'''


def _bench() -> ModuleType:
    spec = importlib.util.spec_from_file_location("planner_bench_under_test",
                                                  ROOT / "benchmarks" / "planner.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def fake_checkout(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    folder = tmp_path / "PathPlanning" / "HybridAStar"
    folder.mkdir(parents=True)
    (folder / "car.py").write_text(FAKE_CAR)
    (folder / "hybrid_a_star.py").write_text(FAKE_PLANNER)
    monkeypatch.setattr(sys, "path", list(sys.path))  # the loader's insert is undone
    for name in ("car", "hybrid_a_star"):
        monkeypatch.delitem(sys.modules, name, raising=False)
    yield tmp_path
    for name in ("car", "hybrid_a_star"):
        sys.modules.pop(name, None)


def test_side_by_side_drives_the_checkout_with_the_stored_setup(
        fake_checkout: Path, capsys: pytest.CaptureFixture[str]) -> None:
    warm_up()
    bench = _bench()
    layouts = {p.stem: hp.load_scenario(p) for p in PEER}
    out = bench.python_robotics_side_by_side(fake_checkout, layouts, repeats=2)
    assert capsys.readouterr().out == ""  # its prints do not reach the JSON on stdout
    rows = out["per_layout"]
    assert set(rows) == {"b_center_rect", "c_parking_uturn", "d_parking_slot"}
    calls = sys.modules["hybrid_a_star"].CALLS
    assert len(calls) == 6  # two per layout, alternating with ours
    for name, row in rows.items():
        assert row["ours_status"] == "FOUND"
        assert row["python_robotics_expansions"] == 3
        assert row["python_robotics_cpu_s"] >= 0.02 and row["ours_cpu_s"] > 0.0
        assert row["python_robotics_over_ours"] == pytest.approx(
            row["python_robotics_cpu_s"] / row["ours_cpu_s"], rel=2e-3, abs=0.01)
        assert row["python_robotics_stored_time_s"] == bench.PYTHON_ROBOTICS[name][0]
        sc = layouts[name]
        start, goal = sc.ego.pose, sc.ego.goal
        assert row["python_robotics_length_m"] == pytest.approx(
            math.hypot(goal.x - start.x, goal.y - start.y), abs=1e-3)
    for call in calls:
        assert call["N_STEER"] == 5 and call["XY"] == 1.0 and call["xy_arg"] == 1.0
        assert call["yaw_arg"] == pytest.approx(math.radians(15.0))
        assert call["MAX_STEER"] == call["car_MAX_STEER"] == pytest.approx(math.radians(45))
        # The peer layouts' car: 3.0 m x 1.6 m, 2.5 m ahead of the rear axle, wheelbase 2 m.
        assert call["car"] == pytest.approx((2.0, 1.6, 2.5, 0.5, 1.0, math.hypot(1.5, 0.8)))
        assert call["WB"] == call["move_L"] == 2.0
        assert call["BUBBLE_R"] == pytest.approx(math.hypot(1.5, 0.8))
        assert call["animation"] is False
        pts = np.column_stack([call["ox"], call["oy"]])
        # The bounds' sides, sampled at most 0.1 m apart (every point of them within 0.05 m).
        side = np.column_stack([np.linspace(0.0, 20.0, 401), np.zeros(401)])
        up, right = np.array([0.0, 20.0]), np.array([20.0, 0.0])
        for ring in (side, side[:, ::-1], side + up, side[:, ::-1] + right):
            gaps = np.min(np.hypot(*(ring[:, None, :] - pts[None, :, :]).transpose(2, 0, 1)),
                          axis=1)
            assert gaps.max() <= 0.05 + 1e-9
    # Every obstacle vertex of d reaches it as a point.
    d = next(c for c in calls if c["goal"][:2] == [9.0, 9.0])
    pts = np.column_stack([d["ox"], d["oy"]])
    for poly in hp.load_scenario(PEER[2]).static_obstacles:
        for vx, vy in poly.points:
            assert np.min(np.hypot(pts[:, 0] - vx, pts[:, 1] - vy)) < 1e-9


def test_missing_checkout_is_one_line_and_exit_2(tmp_path: Path) -> None:
    res = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "planner.py"), "--only",
                          "cpu", "--pythonrobotics", str(tmp_path)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and str(tmp_path) in lines[0] and "--pythonrobotics" in lines[0]
    assert res.stdout == ""
