"""Lockstep: a simulated clock, an in-memory bus, no network, as fast as the CPU allows.

The field and any cloud-side component (planner worker, metrics) share one ``MemoryBus``; the
caller advances the clock in fixed ticks.  Each tick: deliver what is due, let every component
act at that time, deliver again (so a reply to a message delivered this tick is on the bus
before the next one).  Injected latency and loss apply per participant link, as in real time.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

from sim.field import PHYSICS_HZ, SimField
from sim.transport import (
    ImpairedLink,
    Impairment,
    Link,
    LinkOutage,
    ManualScheduler,
    MemoryBus,
    MemoryLink,
)
from sim.vut import DriverModel, load_driver
from solver import catalog

# Simulated clocks start at a plausible unix time: protocol timestamps must be > 0, and logs
# read better with a real-looking date.
DEFAULT_T0_S = 1_700_000_000.0

Tick = Callable[[float], None]


class Lockstep:
    """A SimField on a MemoryBus with a clock the caller advances."""

    def __init__(
        self,
        *,
        scenario_key: str = "left-turn",
        field_id: str = "sim",
        vut: str | DriverModel = "nominal",
        impairment: Impairment | None = None,
        place_on_reset: bool = True,
        rate_hz: float = 20.0,
        t0_s: float = DEFAULT_T0_S,
        seed: int = 0,
        outages: Mapping[str, LinkOutage] | None = None,
    ) -> None:
        """``impairment``: latency, loss and skewed clocks on the participants' links;
        ``outages``: per participant, a switch that cuts its link (``LinkOutage.cut``)."""
        self.scheduler = ManualScheduler(t0_s)
        self.bus = MemoryBus(self.scheduler)
        self.scenario = catalog.get(scenario_key)
        driver = load_driver(vut) if isinstance(vut, str) else vut
        links: dict[str, Link] = {}
        for i, spec in enumerate(self.scenario.participants):
            link: Link = self.bus.link(f"sim-{field_id}-{spec.id}")
            outage = (outages or {}).get(spec.id)
            if (impairment is not None and impairment.active) or outage is not None:
                link = ImpairedLink(
                    link,
                    impairment or Impairment(),
                    self.scheduler,
                    seed=seed + i,
                    participant=spec.id,
                    outage=outage,
                )
            links[spec.id] = link
        self.field = SimField(
            scenario=self.scenario,
            field_id=field_id,
            links=links,
            driver=driver,
            t_start_s=t0_s,
            rate_hz=rate_hz,
            place_on_reset=place_on_reset,
            seed=seed,
        )
        self.dt_s = 1.0 / PHYSICS_HZ
        self._ticks: list[Tick] = []
        self._t = t0_s

    @property
    def t_s(self) -> float:
        return self._t

    def client(self, client_id: str) -> MemoryLink:
        """A link for a cloud-side component (it sees what the field publishes, and commands it)."""
        return self.bus.link(client_id)

    def on_tick(self, tick: Tick) -> None:
        """Call ``tick(t_s)`` once per simulated tick, after the field has advanced."""
        self._ticks.append(tick)

    def step(self) -> None:
        self._t += self.dt_s
        self.scheduler.advance(self._t)
        self.field.advance(self._t)
        for tick in self._ticks:
            tick(self._t)
        self.scheduler.advance(self._t)

    def run_for(self, duration_s: float) -> None:
        end = self._t + duration_s - 1e-9
        while self._t < end:
            self.step()

    def run_until(self, condition: Callable[[], bool], *, timeout_s: float) -> bool:
        """Step until ``condition()`` holds (True) or ``timeout_s`` of simulated time pass."""
        end = self._t + timeout_s
        while self._t < end:
            if condition():
                return True
            self.step()
        return condition()
