"""Post-encroachment time over a conflict area: measured after the fact and predicted live.

PET = the time the second vehicle enters the conflict area minus the time the first one left it
(Allen et al., 1978; METHOD.md).  Signed PET ψ (paper Eq. 10, METHOD.md): positive when the VUT
passes first, negative when it yields.  PET is *undefined* (None), not zero, when a vehicle never
passes through the area, and when both were in the area at the same time: that is an
``Overlap`` (a collision course, or a collision), not a PET.  ``encounter`` says which of the
three a pair of passages is; an overlap is attributed to whoever entered the area while the
other was in it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from solver.conflict import Occupancy
from solver.geometry import FloatArray


@dataclass(frozen=True)
class Passage:
    """When a vehicle entered and left the conflict area (one clock, s); None if it did not."""

    t_in_s: float | None
    t_out_s: float | None


@dataclass(frozen=True)
class PetResult:
    pet_s: float
    """Entry of the second minus exit of the first (s); >= 0 (an overlap is no PET)."""
    signed_pet_s: float
    """ψ: +pet when the VUT passed first, -pet when it yielded."""
    first: str
    """Which vehicle left the area first: "vut" or "target"."""


def _crossing_time(t: FloatArray, s: FloatArray, s_mark: float) -> float | None:
    """First time s(t) reaches s_mark, linearly interpolated between samples."""
    above = s >= s_mark
    if not above.any():
        return None
    k = int(np.argmax(above))
    if k == 0:
        return float(t[0]) if s[0] >= s_mark else None
    s0, s1 = s[k - 1], s[k]
    frac = (s_mark - s0) / (s1 - s0) if s1 != s0 else 0.0
    return float(t[k - 1] + frac * (t[k] - t[k - 1]))


def passage(t: FloatArray, s: FloatArray, occupancy: Occupancy) -> Passage:
    """Entry and exit times from a sampled arc-length trajectory (vehicles do not reverse)."""
    t_arr, s_arr = np.asarray(t, dtype=float), np.maximum.accumulate(np.asarray(s, dtype=float))
    if len(t_arr) == 0:
        return Passage(None, None)
    t_in = _crossing_time(t_arr, s_arr, occupancy.s_in_m)
    t_out = _crossing_time(t_arr, s_arr, occupancy.s_out_m)
    if t_in is None and s_arr[0] >= occupancy.s_in_m:
        t_in = float(t_arr[0])
    return Passage(t_in, t_out)


Who = Literal["vut", "target"]


@dataclass(frozen=True)
class Overlap:
    """Both vehicles in the conflict area at the same time (one clock, s)."""

    started_by: Who
    """Who entered the area while the other was in it (the later entry; on a tie, the one
    that left last, i.e. drove deeper into the other's way)."""
    t_start_s: float
    """When the second entered."""
    t_end_s: float | None
    """When the first of them left; None when neither left while observed."""

    @property
    def duration_s(self) -> float | None:
        return None if self.t_end_s is None else self.t_end_s - self.t_start_s


def overlap(vut: Passage, target: Passage) -> Overlap | None:
    """The time both were in the area, if any.  A vehicle that entered and has not left (as
    far as observed) is in it until the end of the record."""
    if vut.t_in_s is None or target.t_in_s is None:
        return None
    start = max(vut.t_in_s, target.t_in_s)
    ends = [t for t in (vut.t_out_s, target.t_out_s) if t is not None]
    # Both still inside at the end of the record count as an overlap that did not end.
    if len(ends) == 2 and min(ends) <= start:
        return None
    if len(ends) == 1 and ends[0] <= start:
        return None
    end = min(ends) if ends else None
    if vut.t_in_s != target.t_in_s:
        who: Who = "vut" if vut.t_in_s > target.t_in_s else "target"
    else:
        v_out = vut.t_out_s if vut.t_out_s is not None else float("inf")
        t_out = target.t_out_s if target.t_out_s is not None else float("inf")
        who = "vut" if v_out >= t_out else "target"
    return Overlap(started_by=who, t_start_s=start, t_end_s=end)


def encounter(vut: Passage, target: Passage) -> PetResult | Overlap | None:
    """What two passages were: an ``Overlap`` (both in the area at once), a PET (each passed
    through, one after the other), or None (a vehicle never passed through)."""
    both = overlap(vut, target)
    if both is not None:
        return both
    if None in (vut.t_in_s, vut.t_out_s, target.t_in_s, target.t_out_s):
        return None
    assert vut.t_in_s is not None and vut.t_out_s is not None
    assert target.t_in_s is not None and target.t_out_s is not None
    if vut.t_out_s <= target.t_in_s:
        gap = target.t_in_s - vut.t_out_s
        return PetResult(pet_s=gap, signed_pet_s=gap, first="vut")
    gap = vut.t_in_s - target.t_out_s
    return PetResult(pet_s=gap, signed_pet_s=-gap, first="target")


def signed_separation_s(vut: Passage, target: Passage) -> float | None:
    """ψ extended through overlaps, for planning on *nominal* motions (root finding over a
    start distance, solver.exposure.sampling): the signed PET when there is one, and through an
    overlap the entry of the second minus the exit of the first (< 0), signed by who leaves
    first.  Not a measurement: a measured overlap is an ``Overlap``, never a number of this
    kind.  None when a vehicle does not pass through the area."""
    if None in (vut.t_in_s, vut.t_out_s, target.t_in_s, target.t_out_s):
        return None
    assert vut.t_in_s is not None and vut.t_out_s is not None
    assert target.t_in_s is not None and target.t_out_s is not None
    if vut.t_out_s <= target.t_out_s:
        return target.t_in_s - vut.t_out_s
    return -(vut.t_in_s - target.t_out_s)


def pet(vut: Passage, target: Passage) -> PetResult | None:
    """Measured PET of two passages; None when either vehicle did not pass through the area,
    or when both were in it at once (``encounter`` tells that ``Overlap`` apart)."""
    found = encounter(vut, target)
    return found if isinstance(found, PetResult) else None


def predicted_passage(
    *, t_s: float, s_m: float, speed_mps: float, occupancy: Occupancy, past: Passage
) -> Passage:
    """Constant-speed extrapolation of entry and exit, keeping what has already happened."""
    v = max(speed_mps, 0.0)

    def eta(s_mark: float) -> float | None:
        if s_m >= s_mark:
            return None
        return t_s + (s_mark - s_m) / v if v > 0.05 else None

    t_in = past.t_in_s if past.t_in_s is not None else eta(occupancy.s_in_m)
    t_out = past.t_out_s if past.t_out_s is not None else eta(occupancy.s_out_m)
    return Passage(t_in, t_out)


def time_to_point(*, s_m: float, speed_mps: float, s_point_m: float) -> float | None:
    """Time to reach an arc length at constant speed (s); None when stopped or already past."""
    if s_m >= s_point_m or speed_mps <= 0.05:
        return None
    return (s_point_m - s_m) / speed_mps
