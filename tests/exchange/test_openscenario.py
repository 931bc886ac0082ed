"""exchange.openscenario: a recorded run as OpenSCENARIO 1.2, checked by the ASAM quality
checker and read back."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from exchange.bundle import Bundle
from exchange.errors import ExportError
from exchange.frame import ExportFrame
from exchange.openscenario import scenario_file
from exchange.recording import RecordedParticipant, RecordedRun, Track
from solver import catalog
from tests.exchange.qc import check, problems
from tests.exchange.runs import SITE, made_up_run, vertices


def written(run: RecordedRun, directory: Path) -> tuple[Path, Path]:
    bundle = Bundle()
    entry = bundle.add(run)
    bundle.write(directory)
    return directory / entry.scenario_file, directory / entry.road_file


@pytest.mark.parametrize("site", [None, SITE], ids=["map frame", "on a site"])
@pytest.mark.parametrize("key", sorted(catalog.scenarios()))
def test_every_scenario_passes_the_quality_checker(key, site, tmp_path: Path) -> None:
    xosc_path, xodr_path = written(made_up_run(key, site=site), tmp_path)
    xosc_report = check("xosc", xosc_path, tmp_path)
    xodr_report = check("xodr", xodr_path, tmp_path)
    assert problems(xosc_report) == []
    assert problems(xodr_report) == []
    # The schema, reference and parameter checkers did run.
    ran = {c.id for c in xosc_report if c.status.name == "COMPLETED"}
    assert {
        "check_asam_xosc_xml_valid_schema",
        "check_asam_xosc_reference_control_resolvable_entity_references",
        "check_asam_xosc_parameters_valid_parameter_declaration_in_catalogs",
    } <= ran
    assert "check_asam_xodr_xml_valid_schema" in {
        c.id for c in xodr_report if c.status.name == "COMPLETED"
    }


def test_the_checker_finds_a_reference_to_nobody(tmp_path: Path) -> None:
    xosc_path, _ = written(made_up_run(), tmp_path)
    broken = xosc_path.read_text().replace('entityRef="t1"', 'entityRef="t9"')
    xosc_path.write_text(broken)
    found = problems(check("xosc", xosc_path, tmp_path))
    assert any("resolvable_entity_references" in p for p in found), found


@pytest.mark.parametrize("site", [None, SITE], ids=["map frame", "on a site"])
def test_the_trajectories_read_back_as_recorded(site) -> None:
    run = made_up_run(site=site)
    back = vertices(scenario_file(run, road_file="left-turn.xodr"))
    frame = ExportFrame.of(site)
    assert set(back) == {p.id for p in run.participants}
    for p in run.participants:
        v = back[p.id]
        assert len(v) == len(p.track.t_s) == 160
        np.testing.assert_array_equal(v[:, 0], p.track.t_s)  # the recorded times, exactly
        x, y = frame.to_map(v[:, 1], v[:, 2])
        np.testing.assert_allclose(x, p.track.x_m, rtol=0, atol=1e-9)
        np.testing.assert_allclose(y, p.track.y_m, rtol=0, atol=1e-9)
        np.testing.assert_allclose(v[:, 3] - frame.rotation_rad, p.track.yaw_rad, atol=1e-12)
    # Times are seconds since the run's start, not the field's unix clock.
    assert 0.0 <= back["vut"][0, 0] < 0.05


def test_the_parameters_are_declared() -> None:
    run = made_up_run()
    root = ET.fromstring(scenario_file(run, road_file="left-turn.xodr"))
    declared = {
        d.attrib["name"]: (d.attrib["parameterType"], d.attrib["value"])
        for d in root.iterfind("ParameterDeclarations/ParameterDeclaration")
    }
    assert declared.pop("scenario") == ("string", "left-turn")
    assert declared.pop("method") == ("string", "troublemaker")
    assert {k: float(v) for k, (_, v) in declared.items()} == run.params
    assert {t for t, _ in declared.values()} == {"double"}
    header = {
        p.attrib["name"]: p.attrib["value"] for p in root.iterfind("FileHeader/Properties/Property")
    }
    assert header["troublemaker:signed_pet_s"] == "-1.41"
    assert header["troublemaker:state"] == "completed"
    assert root.find("RoadNetwork/LogicFile").attrib["filepath"] == "left-turn.xodr"
    # The run ends when the last recording does.
    stop = root.find("Storyboard/StopTrigger//SimulationTimeCondition")
    assert float(stop.attrib["value"]) == max(p.track.t_s[-1] for p in run.participants)


def test_more_participants_and_a_pedestrian(tmp_path: Path) -> None:
    """Participants come from the run: a second target and a pedestrian need nothing new."""
    run = made_up_run()
    vut, t1 = run.participants
    t = t1.track
    walker = RecordedParticipant(
        id="p1",
        role="target",
        category="pedestrian",
        length_m=0.6,
        width_m=0.5,
        height_m=1.8,
        wheelbase_m=None,
        track=Track(t.t_s, t.y_m * 0 + 12.0, np.linspace(-8.0, 8.0, len(t.t_s)), t.yaw_rad * 0),
    )
    t2 = RecordedParticipant(**{**t1.__dict__, "id": "t2"})
    bigger = RecordedRun(**{**run.__dict__, "participants": (vut, t1, t2, walker)})
    xosc_path, _ = written(bigger, tmp_path)
    assert problems(check("xosc", xosc_path, tmp_path)) == []
    root = ET.parse(xosc_path).getroot()
    assert root.find("Entities/ScenarioObject[@name='p1']/Pedestrian") is not None
    assert set(vertices(xosc_path.read_bytes())) == {"vut", "t1", "t2", "p1"}


def test_what_cannot_be_exported_is_refused() -> None:
    run = made_up_run()
    with pytest.raises(ExportError, match="cannot be an OpenSCENARIO parameter"):
        scenario_file(
            RecordedRun(**{**run.__dict__, "params": {"not a name": 1.0}}), road_file="x.xodr"
        )
    with pytest.raises(ExportError, match="not finite"):
        scenario_file(
            RecordedRun(**{**run.__dict__, "params": {"v": float("nan")}}), road_file="x.xodr"
        )
    t = np.array([0.0, 0.1])
    with pytest.raises(ExportError, match="at least two poses"):
        Track(t[:1], t[:1], t[:1], t[:1])
    with pytest.raises(ExportError, match="must increase"):
        Track(t[::-1], t, t, t)
    with pytest.raises(ExportError, match="letters, digits"):
        RecordedRun(**{**run.__dict__, "name": "../run"})
