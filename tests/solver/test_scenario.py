import pytest

from solver import catalog
from solver.scenario import ScenarioError


def test_defaults_give_start_poses_on_the_routes() -> None:
    scenario = catalog.get("left-turn")
    concrete = scenario.concrete({})
    vut = concrete.start_pose("vut")
    target = concrete.start_pose("t1")
    assert vut.x_m == pytest.approx(1.75) and vut.y_m < -50
    assert target.x_m == pytest.approx(-5.25)
    # The target starts its configured distance before the conflict point.
    assert target.y_m - scenario.conflict("t1").point[1] == pytest.approx(8.0, abs=0.01)


def test_target_start_distance_parameter_moves_the_target() -> None:
    concrete = catalog.get("left-turn").concrete({"target_start_distance_m": 30.0})
    assert concrete.start_pose("t1").y_m == pytest.approx(31.05, abs=0.05)


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"target_speed_mps": 100.0}, "outside its range"),
        ({"warp_factor": 9.0}, "unknown parameter"),
        ({"trigger_ttc_min_s": 6.0, "trigger_ttc_max_s": 5.0}, "is empty"),
        ({"target_speed_mps": float("nan")}, "finite number"),
    ],
)
def test_impossible_parameters_get_a_clear_error(params: dict, message: str) -> None:
    with pytest.raises(ScenarioError, match=message):
        catalog.get("left-turn").concrete(params)


def test_unknown_scenario() -> None:
    with pytest.raises(ScenarioError, match="unknown scenario"):
        catalog.get("roundabout")


def test_a_method_keeps_only_its_own_parameters() -> None:
    scenario = catalog.get("left-turn")
    values = scenario.concrete({"target_pet_s": 2.0}).params
    assert "target_pet_s" not in scenario.params_for("baseline", values)
    assert scenario.params_for("troublemaker", values) == values
    psi = next(p for p in scenario.parameters if p.name == "target_pet_s")
    assert psi.methods == ("troublemaker",)
