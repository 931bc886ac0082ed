from __future__ import annotations

from fastapi import APIRouter

from backend.deps import CallerDep, SettingsDep
from backend.field.site import field_site, site_out
from backend.scenarios import service
from backend.scenarios.schemas import MapOut, ScenarioOut

router = APIRouter(prefix="/api/scenarios", tags=["scenarios"])


@router.get("")
def list_scenarios(caller: CallerDep) -> list[ScenarioOut]:
    return service.list_scenarios()


@router.get("/{key}")
def get_scenario(key: str, caller: CallerDep) -> ScenarioOut:
    return service.describe(service.get_scenario(key))


@router.get("/{key}/map")
def get_map(key: str, caller: CallerDep, settings: SettingsDep) -> MapOut:
    """The scenario's map in the map frame, with the field's site (north, geofences) if any."""
    site = field_site(settings)
    out = service.map_of(service.get_scenario(key))
    return out if site is None else out.model_copy(update={"site": site_out(site)})
