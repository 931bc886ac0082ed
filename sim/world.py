"""What the field knows at each step: every participant's true state, and who holds which
conflict area while driving back to a start pose."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from solver.conflict import Occupancy

if TYPE_CHECKING:
    from sim.participant import Participant

ZONE_MARGIN_M = 1.0
"""Added to both ends of an occupancy interval before anyone else may enter (m)."""


@dataclass(frozen=True)
class SharedZone:
    """A conflict area on the routes of two participants (``solver.conflict``)."""

    a: str
    occupancy_a: Occupancy
    b: str
    occupancy_b: Occupancy

    def range_of(self, pid: str) -> tuple[float, float] | None:
        """The arc-length interval of ``pid``'s route in which it blocks the zone (m)."""
        occ = self.occupancy_a if pid == self.a else self.occupancy_b if pid == self.b else None
        if occ is None:
            return None
        return occ.s_in_m - ZONE_MARGIN_M, occ.s_out_m + ZONE_MARGIN_M

    def other(self, pid: str) -> str:
        return self.b if pid == self.a else self.a


class World:
    """Participants by id, the shared zones, and the zone holders (one per zone)."""

    def __init__(
        self, participants: dict[str, Participant], zones: tuple[SharedZone, ...] = ()
    ) -> None:
        self.participants = participants
        self.zones = zones
        self._holder: dict[int, str] = {}

    def others(self, pid: str) -> dict[str, Participant]:
        return {k: p for k, p in self.participants.items() if k != pid}

    def zones_of(self, pid: str) -> list[tuple[int, float, float]]:
        """(zone index, s from, s to) of every zone on ``pid``'s route."""
        found = []
        for i, z in enumerate(self.zones):
            r = z.range_of(pid)
            if r is not None:
                found.append((i, r[0], r[1]))
        return found

    def inside(self, index: int, pid: str) -> bool:
        r = self.zones[index].range_of(pid)
        if r is None or pid not in self.participants:
            return False
        s, _ = self.participants[pid].route_position()
        return r[0] <= s <= r[1]

    def _prune(self) -> None:
        # A hold lasts while its participant is driving back: a stop, e-stop or arrival ends it.
        for index, pid in list(self._holder.items()):
            p = self.participants.get(pid)
            if p is None or p.mode != "resetting" or p.drive_back is None:
                del self._holder[index]

    def request(self, index: int, pid: str) -> str | None:
        """Take zone ``index`` for ``pid``; None if granted, else who is in the way."""
        self._prune()
        holder = self._holder.get(index)
        if holder == pid:
            return None
        other = self.zones[index].other(pid)
        # A participant already inside must be let out, whatever the other does.
        if self.inside(index, pid) or (holder is None and not self.inside(index, other)):
            self._holder[index] = pid
            return None
        return holder or other

    def holders(self) -> dict[int, str]:
        """Zone index -> the participant holding it (a copy)."""
        self._prune()
        return dict(self._holder)

    def release(self, index: int, pid: str) -> None:
        if self._holder.get(index) == pid:
            del self._holder[index]

    def release_all(self, pid: str) -> None:
        for index in [i for i, h in self._holder.items() if h == pid]:
            del self._holder[index]
