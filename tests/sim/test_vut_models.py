"""Bring-your-own VUT models: the worked example of docs/vut-models.md, loaded from a file."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from sim.vut import load_driver
from tests.sim.helpers import left_turn

DOC = Path(__file__).resolve().parents[2] / "docs" / "vut-models.md"


def example_source() -> str:
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
    assert len(blocks) == 1, "docs/vut-models.md has one python example"
    return blocks[0]


def test_the_documented_example_loads_from_a_file_and_drives(tmp_path: Path):
    path = tmp_path / "my_vut.py"
    path.write_text(example_source())
    spec = f"{path}:StopLineDriver"
    model = load_driver(spec)
    assert model.default_cruise_speed_mps == 7.0
    trace = left_turn(spec, target_distance_m=30.0, target_speed_mps=3.0, duration_s=25.0)
    assert "waiting at the stop line" in trace.decisions
    assert not trace.overlapped()
    result = trace.pet()
    assert result is not None and result.first == "target", "it waited, then went"
    v = np.array(trace.speed_mps["vut"])
    assert v.max() > 6.0


def test_a_failing_model_makes_a_controlled_stop(tmp_path: Path):
    from sim.lockstep import Lockstep
    from tests.sim.helpers import Cloud

    path = tmp_path / "broken.py"
    path.write_text(
        "class Broken:\n"
        "    default_cruise_speed_mps = 5.0\n"
        "    def reset(self):\n"
        "        self.n = 0\n"
        "    def step(self, obs):\n"
        "        self.n += 1\n"
        "        if self.n > 300:\n"
        "            raise RuntimeError('sensor fusion exploded')\n"
        "        from sim.vut import DriverCommand\n"
        "        return DriverCommand(1.0)\n"
    )
    ls = Lockstep(field_id="bk", vut=f"{path}:Broken")
    cloud = Cloud(ls.client("c"), "bk")
    ls.run_for(0.1)
    cloud.control("vut", "start", ls.t_s)
    ls.run_for(4.0)
    status = cloud.status["vut"]
    assert status.mode in ("stopping", "stopped")
    assert "sensor fusion exploded" in status.detail
    assert ls.run_until(lambda: cloud.status["vut"].mode == "stopped", timeout_s=5.0)


RECORDING_VUT = """
from helper_next_to_it import SPEED_MPS  # a module in the model's own folder

from sim.vut import DriverCommand


class Recording:
    default_cruise_speed_mps = SPEED_MPS
    resets = []
    seen = []

    def reset(self, *, seed, run):
        Recording.resets.append((seed, run))

    def step(self, obs):
        if not Recording.seen:
            Recording.seen.append(obs)
        return DriverCommand(0.0)
"""


def _start_once(vut: object, *, seed: int, field_id: str = "rec"):  # type: ignore[no-untyped-def]
    from sim.lockstep import Lockstep
    from tests.sim.helpers import Cloud

    ls = Lockstep(field_id=field_id, vut=vut, seed=seed)  # type: ignore[arg-type]
    cloud = Cloud(ls.client("c"), field_id)
    ls.run_for(0.1)
    cloud.control("vut", "start", ls.t_s)
    ls.run_for(0.2)
    return ls


def _recording(tmp_path: Path):  # type: ignore[no-untyped-def]
    (tmp_path / "helper_next_to_it.py").write_text("SPEED_MPS = 6.5\n")
    (tmp_path / "recording.py").write_text(RECORDING_VUT)
    return load_driver(f"{tmp_path / 'recording.py'}:Recording")


def test_a_model_gets_a_seed_and_run_index_and_imports_from_its_own_folder(tmp_path: Path):
    model = _recording(tmp_path)  # imports helper_next_to_it from the file's folder
    assert model.default_cruise_speed_mps == 6.5
    for seed in (1, 1, 2):
        _start_once(model, seed=seed)
    resets = type(model).resets  # type: ignore[attr-defined]
    assert [run for _, run in resets] == [1, 1, 1], "the first start of each field"
    seeds = [seed for seed, _ in resets]
    assert seeds[0] == seeds[1] != seeds[2], "the same field seed and run, the same seed"


def test_the_observation_names_the_targets_with_their_routes_and_conflict_intervals(
    tmp_path: Path,
):
    model = _recording(tmp_path)
    ls = _start_once(model, seed=0, field_id="rec2")
    obs = type(model).seen[0]  # type: ignore[attr-defined]
    sc = ls.scenario
    assert set(obs.targets) == {t.id for t in sc.targets} == {"t1"}
    view = obs.targets["t1"]
    assert view.route is sc.path("t1")
    area = sc.conflict("t1")
    assert view.conflict.own_s_in_m == area.a.s_in_m and view.conflict.own_s_out_m == area.a.s_out_m
    assert view.conflict.target_s_in_m == area.b.s_in_m
    assert view.conflict.target_s_out_m == area.b.s_out_m
    s, _ = sc.path("t1").to_frenet(obs.others["t1"].x_m, obs.others["t1"].y_m)
    assert view.s_m == pytest.approx(float(s), abs=0.05)


def test_a_model_with_a_plain_reset_is_still_reset():
    from sim.vut import resetter

    class Plain:
        default_cruise_speed_mps = 5.0
        n = 0

        def reset(self):
            self.n += 1

        def step(self, obs):
            raise AssertionError

    class Keywords(Plain):
        def reset(self, **kwargs):
            self.got = kwargs

    plain, kw = Plain(), Keywords()
    resetter(plain)(7, 3)
    resetter(kw)(7, 3)
    assert plain.n == 1 and kw.got == {"seed": 7, "run": 3}
