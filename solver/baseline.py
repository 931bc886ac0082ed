"""The paper's baseline (Sec. V-A.2): a predefined trigger.

The target waits at its start until the VUT's time to the conflict point enters the trigger
window (4.5-5.5 s by default), then drives straight through at a constant speed (3 m/s).
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class BaselineTrigger:
    ttc_min_s: float = 4.5
    ttc_max_s: float = 5.5
    target_speed_mps: float = 3.0
    triggered_at_s: float | None = None
    _last_ttc_s: float | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        if not 0.0 < self.ttc_min_s <= self.ttc_max_s:
            raise ValueError(f"trigger window {self.ttc_min_s}..{self.ttc_max_s} s is empty")
        if self.target_speed_mps <= 0.0:
            raise ValueError("the baseline target speed must be positive")

    def desired_speed(self, *, t_s: float, vut_time_to_conflict_s: float | None) -> float:
        """Target speed command at time ``t_s`` given the VUT's time to the conflict point."""
        ttc, last = vut_time_to_conflict_s, self._last_ttc_s
        if self.triggered_at_s is None and ttc is not None:
            inside = self.ttc_min_s <= ttc <= self.ttc_max_s
            # A late sample must not let the VUT's time to the conflict jump over the window.
            jumped = last is not None and last > self.ttc_max_s and ttc < self.ttc_min_s
            if inside or jumped:
                self.triggered_at_s = t_s
        self._last_ttc_s = ttc
        return self.target_speed_mps if self.triggered_at_s is not None else 0.0
