"""Bring-your-own VUT models: the worked example of docs/vut-models.md, loaded from a file."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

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
