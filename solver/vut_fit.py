"""Learn the VUT: fit the planner's follower model to what the VUT did (issue 14).

The planner predicts the VUT with its follower QP (solver.game.follower), whose parameters are
the paper's generic driver: it reacts in 0.4 s, keeps a post-encroachment margin τ of 1 s with the
target, cruises at the set speed and takes the turn at 2 m/s² lateral.  A VUT on a track is
someone else's ADS, and where it differs the planner aims at a conflict the VUT then does not
create.  Its states are all a track gives, so the parameters are fitted to them, by replaying the
model against the run:

    at every replay cycle t_c (0.5 s apart) before the VUT has left the conflict area, the model is
    put in the VUT's recorded state, told the target's realised crossing (the gate time the
    planner's own plan gives it in the game), and its predicted path over the next
    ``horizon_s`` is compared with the VUT's recorded one.

The loss of one run for parameters θ is the mean squared error of those predictions; the run's
log-likelihood is -n_c · loss / (2σ²), with n_c the number of replay cycles (the points of one
prediction are strongly correlated, the cycles much less: counting every point would make a
single run decisive).  The parameters and what identifies them:

- the cruise speed and the lateral acceleration in the turn: from the VUT's free driving (the
  model without the safety rows, on the part of the run before the target is near); fitted first,
  by least squares over a grid, because they shape every later prediction;
- the reaction time and τ: jointly on a grid, τ separately for each passing order (``behind``:
  the target passed first and the VUT waited for it; ``front``: the VUT passed first and kept
  that margin ahead of the target).  A run identifies only the τ of its own passing order; the
  other side's likelihood is flat and stays at the prior.  Reaction time and τ_behind trade
  off where the VUT starts from rest behind the target (both delay its start): the grid keeps
  the trade-off as a ridge in the posterior rather than a point, and the planner uses the
  posterior mode.

Across a campaign the posterior is the prior plus the sum of the runs' log-likelihoods over the
same grid (``VutPosterior.observe``): small, immutable and JSON-serialisable, so it is campaign
state that survives a worker restart.  The prior is the paper's generic driver, a Gaussian on the
grid around its values.  Limits (docs/method.md): a VUT outside the model's class (one that stops
whenever a target approaches, or creeps) is fitted by the nearest member of the class, which the
calibration and the proposal then have to correct; a parameter that no run has excited stays at
its prior.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.special import logsumexp

from solver.game.follower import FollowerQP, gate_time
from solver.game.reference import FollowerReference, RouteSpeed
from solver.game.types import ConflictGeometry, GameConfig, Strategy
from solver.risk import FloatArray

REACTION_GRID_S: tuple[float, ...] = (0.2, 0.4, 0.6, 0.8, 1.0, 1.2, 1.4)
"""Reaction times the fit considers (s): multiples of the game's step, which the QP rounds to."""
PET_GRID_S: tuple[float, ...] = (0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 5.0)
"""Margins τ the fit considers (s)."""
CRUISE_SCALE_GRID: tuple[float, ...] = (0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2)
"""The VUT's own speed as a fraction of the set speed."""
LAT_ACCEL_GRID_MPS2: tuple[float, ...] = (1.0, 1.5, 2.0, 2.5, 3.0, 4.0)


class VutFitError(ValueError):
    """A run that cannot be fitted (too short, non-finite, or not through the area)."""


@dataclass(frozen=True)
class FollowerParams:
    """The follower model's parameters that are learnt; the defaults are the paper's driver."""

    reaction_s: float = 0.4
    pet_behind_s: float = 1.0
    """τ where the target passes first ("rush"): the VUT enters τ after it left."""
    pet_front_s: float = 1.0
    """τ where the VUT passes first ("yield"): it leaves τ before the target enters."""
    cruise_scale: float = 1.0
    """The VUT's own speed over the set speed."""
    lat_accel_mps2: float = 2.0

    def config(self, base: GameConfig) -> GameConfig:
        """The game's configuration with this VUT model (its speed is the caller's: the
        planner's follower reference is the set speed times ``cruise_scale``)."""
        return replace(
            base,
            follower_reaction_s=self.reaction_s,
            follower_pet_s=self.pet_behind_s,
            follower_pet_front_s=self.pet_front_s,
            follower_lat_accel_mps2=self.lat_accel_mps2,
        )


@dataclass(frozen=True)
class RunTrace:
    """One run as the fit sees it: both participants' arc lengths on one clock.

    ``t_s`` is increasing; the VUT's s, v, a and the target's s are sampled at it (the recorder's
    20 Hz is plenty).  ``curvature_s_m``/``curvature`` describe the VUT's route (to rebuild its
    speed profile for a lateral acceleration); ``set_speed_mps`` is the run's VUT set speed.
    """

    t_s: FloatArray
    vut_s_m: FloatArray
    vut_v_mps: FloatArray
    vut_a_mps2: FloatArray
    target_s_m: FloatArray
    geometry: ConflictGeometry
    set_speed_mps: float
    curvature_s_m: FloatArray
    curvature: FloatArray

    def __post_init__(self) -> None:
        n = len(self.t_s)
        arrays = (self.vut_s_m, self.vut_v_mps, self.vut_a_mps2, self.target_s_m)
        if n < 10 or any(len(a) != n for a in arrays):
            raise VutFitError(f"run trace: need ≥ 10 matching samples, got {n}")
        if not all(np.all(np.isfinite(a)) for a in (self.t_s, *arrays)):
            raise VutFitError("run trace: non-finite samples")
        if np.any(np.diff(self.t_s) <= 0.0):
            raise VutFitError("run trace: time must increase")
        if not (math.isfinite(self.set_speed_mps) and self.set_speed_mps > 0.0):
            raise VutFitError(f"run trace: set speed {self.set_speed_mps} m/s")

    def crossing(self, s: FloatArray, mark: float) -> float | None:
        """First time an arc length reaches ``mark`` (s), None if it never does."""
        reached = np.maximum.accumulate(s) >= mark
        if not reached.any():
            return None
        k = int(np.argmax(reached))
        if k == 0:
            return float(self.t_s[0])
        s0, s1 = s[k - 1], s[k]
        frac = (mark - s0) / (s1 - s0) if s1 != s0 else 0.0
        return float(self.t_s[k - 1] + frac * (self.t_s[k] - self.t_s[k - 1]))

    def order(self) -> Strategy | None:
        """Who passed first, as the game's strategy: "rush" when the target left the area before
        the VUT did, "yield" otherwise; None if either did not leave it."""
        g = self.geometry
        vut_out = self.crossing(self.vut_s_m, g.follower_out_m)
        target_out = self.crossing(self.target_s_m, g.leader_out_m)
        if vut_out is None or target_out is None:
            return None
        return "rush" if target_out < vut_out else "yield"


@dataclass(frozen=True)
class FitSettings:
    cycle_s: float = 0.5
    """Time between replay cycles (s)."""
    horizon_s: float = 5.0
    """How far each prediction is compared (s): the game's horizon."""
    sigma_m: float = 1.0
    """The prediction error one cycle is allowed (m): the likelihood's width."""


def _replay_times(trace: RunTrace, settings: FitSettings, until_s: float) -> FloatArray:
    start, stop = float(trace.t_s[0]), min(until_s, float(trace.t_s[-1]) - settings.horizon_s)
    if stop <= start:
        return np.zeros(0)
    return np.arange(start, stop, settings.cycle_s)


def _state_at(trace: RunTrace, t: float) -> tuple[float, float, float]:
    return (
        float(np.interp(t, trace.t_s, trace.vut_s_m)),
        float(np.interp(t, trace.t_s, trace.vut_v_mps)),
        float(np.interp(t, trace.t_s, trace.vut_a_mps2)),
    )


class _Replayer:
    """Replays the follower model of one configuration against one run."""

    def __init__(self, trace: RunTrace, config: GameConfig, settings: FitSettings) -> None:
        self.trace, self.config, self.settings = trace, config, settings
        self.qp = FollowerQP(config)
        self.t_pred = config.dt_s * np.arange(1, config.horizon + 1)
        self.compare = self.t_pred <= settings.horizon_s + 1e-9

    def route(self, lat_accel_mps2: float, cruise_mps: float) -> RouteSpeed:
        cfg = replace(self.config, follower_lat_accel_mps2=lat_accel_mps2)
        return RouteSpeed.build(
            self.trace.curvature_s_m, self.trace.curvature, cruise_mps=cruise_mps, config=cfg
        )

    def errors(
        self,
        times: FloatArray,
        *,
        route: RouteSpeed,
        cruise_mps: float,
        strategy: Strategy | None,
        leader_crossing_s: float | None,
        pets_s: Sequence[float] = (1.0,),
    ) -> FloatArray:
        """Mean squared prediction error (m²) at each replay time (rows) for each margin τ
        (columns): the model without the safety rows when ``strategy`` is None, else its
        response to the realised gate.  τ enters only the gate time, so each cycle's reference,
        situation and free response serve every τ."""
        tr, cfg = self.trace, self.config
        taus = [replace(cfg, follower_pet_s=p, follower_pet_front_s=p) for p in pets_s]
        t_cmp = self.t_pred[self.compare]
        out = np.empty((len(times), len(taus)))
        for i, t in enumerate(times):
            s, v, a = _state_at(tr, t)
            reference = FollowerReference.build(
                s0_m=s, v0_mps=v, cruise_mps=cruise_mps, config=cfg, route=route
            )
            sit = self.qp.situation(s_m=s, v_mps=v, accel_mps2=a, reference=reference)
            free = self.qp.free(sit)
            recorded = np.interp(t + t_cmp, tr.t_s, tr.vut_s_m)
            for j, tau in enumerate(taus):
                if strategy is None or leader_crossing_s is None:
                    response = free
                else:
                    gate = gate_time(strategy, leader_crossing_s - t, tau)
                    response = self.qp.respond(
                        strategy, sit, gate_s=gate, geometry=tr.geometry, free=free
                    )
                predicted = response.states[1:, 0][self.compare]
                out[i, j] = float(np.mean((predicted - recorded) ** 2))
        return out


def _leader_crossing(trace: RunTrace, strategy: Strategy) -> float | None:
    g = trace.geometry
    mark = g.leader_out_m if strategy == "rush" else g.leader_in_m
    return trace.crossing(trace.target_s_m, mark)


@dataclass(frozen=True)
class RunFit:
    """What one run says about the VUT."""

    cruise_scale: float
    lat_accel_mps2: float
    strategy: Strategy | None
    """The passing order the run identified τ for (None: neither vehicle passed)."""
    loglik: FloatArray
    """len(REACTION_GRID_S) x len(PET_GRID_S): the log-likelihood of (reaction, τ_strategy)."""
    cycles: int


def fit_run(
    trace: RunTrace,
    *,
    base: GameConfig | None = None,
    settings: FitSettings | None = None,
    until_s: float | None = None,
) -> RunFit:
    """Fit one run (up to ``until_s`` on its clock: a run still under way is fitted on what has
    happened so far).

    Coordinate-wise: the (reaction, τ) grid at the set speed and the paper's lateral
    acceleration, then the VUT's own speed and lateral acceleration at the most probable
    (reaction, τ), then the (reaction, τ) grid again at those.  Fitting the speed first would let
    a lower cruise speed explain a VUT that is in fact slowing for the target."""
    base = base or GameConfig()
    settings = settings or FitSettings()
    g = trace.geometry
    end = float(trace.t_s[-1]) if until_s is None else until_s
    vut_out = trace.crossing(trace.vut_s_m, g.follower_out_m)
    if vut_out is not None:
        end = min(end, vut_out)
    times = _replay_times(trace, settings, end)
    if len(times) < 2:
        raise VutFitError("run trace: too short to replay (less than two cycles)")
    strategy = trace.order()
    crossing = None if strategy is None else _leader_crossing(trace, strategy)
    if strategy is None or crossing is None:
        # Neither passed: only the speed can be learnt, from the model without a gate.
        scale, lat = _fit_speed(trace, times, base, settings, None, None, 1.0)
        return RunFit(scale, lat, None, np.zeros((len(REACTION_GRID_S), len(PET_GRID_S))), 0)
    prior = VutPosterior.prior(base=base).behind
    scale, lat = 1.0, base.follower_lat_accel_mps2
    loglik = _grid(trace, times, base, settings, strategy, crossing, scale, lat)
    i, j = np.unravel_index(int(np.argmax(loglik + prior)), loglik.shape)
    config = replace(base, follower_reaction_s=REACTION_GRID_S[int(i)])
    scale, lat = _fit_speed(trace, times, config, settings, strategy, crossing, PET_GRID_S[int(j)])
    loglik = _grid(trace, times, base, settings, strategy, crossing, scale, lat)
    return RunFit(scale, lat, strategy, loglik, len(times))


def _fit_speed(
    trace: RunTrace,
    times: FloatArray,
    config: GameConfig,
    settings: FitSettings,
    strategy: Strategy | None,
    crossing: float | None,
    pet_s: float,
) -> tuple[float, float]:
    """The cruise scale and lateral acceleration that best explain the run (least squares):
    the speed at the paper's lateral acceleration, then the lateral acceleration at that speed
    (one grid each rather than their product: a sixth of the replays, and the two act on
    different parts of the route, the straight approach and the turn)."""
    replayer = _Replayer(trace, config, settings)

    def error(scale: float, lat: float) -> float:
        cruise = scale * trace.set_speed_mps
        squared = replayer.errors(
            times,
            route=replayer.route(lat, cruise),
            cruise_mps=cruise,
            strategy=strategy,
            leader_crossing_s=crossing,
            pets_s=(pet_s,),
        )
        return float(np.mean(squared))

    lat0 = config.follower_lat_accel_mps2
    scale = min(CRUISE_SCALE_GRID, key=lambda c: (error(c, lat0), abs(c - 1.0)))
    lat = min(LAT_ACCEL_GRID_MPS2, key=lambda a: (error(scale, a), abs(a - lat0)))
    return scale, lat


def _grid(
    trace: RunTrace,
    times: FloatArray,
    base: GameConfig,
    settings: FitSettings,
    strategy: Strategy,
    crossing: float,
    scale: float,
    lat: float,
) -> FloatArray:
    """The run's log-likelihood over (reaction, τ) for a given speed and lateral acceleration."""
    cruise = scale * trace.set_speed_mps
    loglik = np.zeros((len(REACTION_GRID_S), len(PET_GRID_S)))
    for i, reaction in enumerate(REACTION_GRID_S):
        rp = _Replayer(
            trace,
            replace(base, follower_reaction_s=reaction, follower_lat_accel_mps2=lat),
            settings,
        )
        squared = rp.errors(
            times,
            route=rp.route(lat, cruise),
            cruise_mps=cruise,
            strategy=strategy,
            leader_crossing_s=crossing,
            pets_s=PET_GRID_S,
        )
        loglik[i] = -np.sum(squared, axis=0) / (2.0 * settings.sigma_m**2)
    return loglik


def _gaussian_prior(grid: tuple[float, ...], mean: float, sd: float) -> FloatArray:
    x = np.asarray(grid, dtype=float)
    prior: FloatArray = -0.5 * ((x - mean) / sd) ** 2
    return prior


def _logsumexp(x: FloatArray, axis: int) -> FloatArray:
    return np.asarray(logsumexp(x, axis=axis), dtype=float)


@dataclass(frozen=True)
class VutPosterior:
    """The campaign's belief about the VUT: log-densities on the fit's grids (immutable)."""

    behind: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))
    """log p(reaction, τ_behind | runs) up to a constant, REACTION_GRID_S x PET_GRID_S."""
    front: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))
    cruise_scales: tuple[float, ...] = ()
    lat_accels_mps2: tuple[float, ...] = ()
    runs: int = 0

    @classmethod
    def prior(
        cls, *, reaction_sd_s: float = 0.4, pet_sd_s: float = 1.5, base: GameConfig | None = None
    ) -> VutPosterior:
        """The paper's generic driver, widened: a Gaussian on each grid around its values."""
        base = base or GameConfig()
        r = _gaussian_prior(REACTION_GRID_S, base.follower_reaction_s, reaction_sd_s)
        p = _gaussian_prior(PET_GRID_S, base.follower_pet_s, pet_sd_s)
        joint = r[:, None] + p[None, :]
        return cls(behind=joint.copy(), front=joint.copy())

    def observe(self, fit: RunFit) -> VutPosterior:
        """The posterior after one more run (its passing order's τ; the reaction from both)."""
        behind, front = self.behind, self.front
        if behind.size == 0:
            fresh = VutPosterior.prior()
            behind, front = fresh.behind, fresh.front
        reaction_only = _logsumexp(fit.loglik, axis=1)  # what the run says about the reaction
        if fit.strategy == "rush":
            behind = behind + fit.loglik
            front = front + reaction_only[:, None]
        elif fit.strategy == "yield":
            front = front + fit.loglik
            behind = behind + reaction_only[:, None]
        return VutPosterior(
            behind=behind,
            front=front,
            cruise_scales=(*self.cruise_scales, fit.cruise_scale),
            lat_accels_mps2=(*self.lat_accels_mps2, fit.lat_accel_mps2),
            runs=self.runs + 1,
        )

    def estimate(self) -> FollowerParams:
        """The most probable parameters (cruise and lateral acceleration: the median over runs).

        The mode, not the mean: the grids are bounded, and a mean over a bounded grid is pulled
        towards its middle even where nothing was observed, so the prior alone would not give
        back the paper's driver."""
        posterior = self if self.behind.size else VutPosterior.prior()
        prior = VutPosterior.prior()
        # One VUT, one reaction time: both tables' reaction marginals combine, sharing the prior
        # (counted once).
        r_log = (
            _logsumexp(posterior.behind, 1)
            + _logsumexp(posterior.front, 1)
            - _logsumexp(prior.behind, 1)
        )
        i = int(np.argmax(r_log))
        return FollowerParams(
            reaction_s=REACTION_GRID_S[i],
            pet_behind_s=PET_GRID_S[int(np.argmax(posterior.behind[i]))],
            pet_front_s=PET_GRID_S[int(np.argmax(posterior.front[i]))],
            cruise_scale=float(np.median(self.cruise_scales)) if self.cruise_scales else 1.0,
            lat_accel_mps2=float(np.median(self.lat_accels_mps2))
            if self.lat_accels_mps2
            else GameConfig().follower_lat_accel_mps2,
        )

    def to_json(self) -> dict[str, object]:
        return {
            "behind": np.round(self.behind, 6).tolist(),
            "front": np.round(self.front, 6).tolist(),
            "cruise_scales": list(self.cruise_scales),
            "lat_accels_mps2": list(self.lat_accels_mps2),
            "runs": self.runs,
            "reaction_grid_s": list(REACTION_GRID_S),
            "pet_grid_s": list(PET_GRID_S),
        }

    @classmethod
    def from_json(cls, data: dict[str, object]) -> VutPosterior:
        if data.get("reaction_grid_s") != list(REACTION_GRID_S) or data.get("pet_grid_s") != list(
            PET_GRID_S
        ):
            raise VutFitError("VUT posterior: stored on other grids than this version's")
        behind = np.asarray(data["behind"], dtype=float)
        front = np.asarray(data["front"], dtype=float)
        shape = (len(REACTION_GRID_S), len(PET_GRID_S))
        if behind.shape != shape or front.shape != shape:
            raise VutFitError(f"VUT posterior: tables must be {shape}")
        runs = data.get("runs", 0)
        if not isinstance(runs, int):
            raise VutFitError("VUT posterior: runs must be an integer")
        return cls(
            behind=behind,
            front=front,
            cruise_scales=tuple(float(x) for x in _floats(data.get("cruise_scales", []))),
            lat_accels_mps2=tuple(float(x) for x in _floats(data.get("lat_accels_mps2", []))),
            runs=runs,
        )


def _floats(value: object) -> list[float]:
    if not isinstance(value, list) or not all(isinstance(x, int | float) for x in value):
        raise VutFitError("VUT posterior: expected a list of numbers")
    return [float(x) for x in value]
