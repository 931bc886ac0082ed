"""A campaign's report: one self-contained HTML file with its charts embedded as PNG.

``write_campaign_report(campaign, out_dir)`` reads a campaign record (the JSON document described
in docs/metrics.md, "The campaign file"), computes every metric with ``solver.metrics`` and the
importance-sampling estimates with ``solver.exposure.estimate`` (so the report and the metrics
cannot disagree), and writes ``<campaign_id>.html``: the provenance of the naturalistic data,
the summary table, the invalid runs with their reasons, the per-run table, and the charts (ψ
densities, the risk histogram naturalistic vs proposal vs measured as in the paper's figure,
PET over time and speed curves per run).  It opens in any browser, without the app.

From the shell: ``python -m engine.report CAMPAIGN.json OUT_DIR``.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
import re
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from solver.conflict import VehicleSize
from solver.exposure.estimate import Estimate, EstimateError, expected_risk, severe_probability
from solver.exposure.kde import NaturalisticDensity
from solver.metrics import CampaignMetrics, Mean, Rate, RunRecord, TargetTrack, campaign_metrics
from solver.risk import SEVERE_RISK, risk_value


class CampaignFileError(ValueError):
    """A campaign record that cannot be reported; the message says which field is wrong."""


# -- reading the campaign record ---------------------------------------------------------------


def _array(value: Any, where: str, *, shape: tuple[int | None, ...] | None = None) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise CampaignFileError(f"{where}: not an array of numbers") from None
    wrong_rank = shape is not None and arr.ndim != len(shape)
    if shape is not None and (
        wrong_rank or any(s is not None and s != a for s, a in zip(shape, arr.shape, strict=True))
    ):
        raise CampaignFileError(f"{where}: shape {arr.shape}, expected {shape}")
    if not np.all(np.isfinite(arr)):
        raise CampaignFileError(f"{where}: contains NaN or infinite values")
    return arr


def _field(obj: Mapping[str, Any], key: str, where: str) -> Any:
    if key not in obj:
        raise CampaignFileError(f"{where}: missing field {key!r}")
    return obj[key]


def _optional_float(value: Any, where: str) -> float | None:
    if value is None:
        return None
    if not isinstance(value, int | float) or not math.isfinite(value):
        raise CampaignFileError(f"{where}: expected a finite number or null, got {value!r}")
    return float(value)


def _start_offset(run: Mapping[str, Any], i: int) -> float | None:
    """The draw's offset of the target start (m), when the run carries its draw."""
    sample = run.get("sample")
    if sample is None:
        return None
    if not isinstance(sample, Mapping):
        raise CampaignFileError(f"runs[{i}].sample: expected an object, got {sample!r}")
    return _optional_float(sample.get("start_offset_m"), f"runs[{i}].sample.start_offset_m")


def runs_from_campaign(campaign: Mapping[str, Any]) -> list[RunRecord]:
    """The campaign's runs as ``RunRecord``s; CampaignFileError names the first bad field."""
    runs = _field(campaign, "runs", "campaign")
    if not isinstance(runs, list) or not runs:
        raise CampaignFileError("campaign: 'runs' must be a non-empty list")
    records = []
    for i, run in enumerate(runs):
        where = f"runs[{i}]"
        t = _array(_field(run, "t_s", where), f"{where}.t_s", shape=(None,))
        n = t.size
        vut = _field(run, "vut", where)
        targets: dict[str, TargetTrack] = {}
        for tid, tr in _field(run, "targets", where).items():
            tw = f"{where}.targets.{tid}"
            lateral = tr.get("lateral_offset_m")
            targets[tid] = TargetTrack(
                speed_mps=_array(_field(tr, "speed_mps", tw), f"{tw}.speed_mps", shape=(n,)),
                pose=_array(_field(tr, "pose", tw), f"{tw}.pose", shape=(n, 3)),
                size=VehicleSize(float(tr["length_m"]), float(tr["width_m"])),
                lateral_offset_m=None
                if lateral is None
                else _array(lateral, f"{tw}.lateral_offset_m", shape=(n,)),
            )
        records.append(
            RunRecord(
                run_id=str(_field(run, "run_id", where)),
                t_s=t,
                vut_speed_mps=_array(
                    _field(vut, "speed_mps", f"{where}.vut"), f"{where}.vut.speed_mps", shape=(n,)
                ),
                vut_pose=_array(
                    _field(vut, "pose", f"{where}.vut"), f"{where}.vut.pose", shape=(n, 3)
                ),
                vut_size=VehicleSize(float(vut["length_m"]), float(vut["width_m"])),
                targets=targets,
                signed_pet_s=_optional_float(run.get("signed_pet_s"), f"{where}.signed_pet_s"),
                vut_entered_conflict=bool(_field(run, "vut_entered_conflict", where)),
                delta_reached=bool(run.get("delta_reached", False)),
                standoff=bool(run.get("standoff", False)),
                psi_target_s=_optional_float(run.get("psi_target_s"), f"{where}.psi_target_s"),
                weight=_optional_float(run.get("weight"), f"{where}.weight"),
            )
        )
    return records


# -- charts --------------------------------------------------------------------------------


def _png(fig: Figure) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    return base64.b64encode(buf.getvalue()).decode("ascii")


SEVERE_COLOUR = "#f4d4d4"


def _psi_chart(
    natural: np.ndarray | None,
    proposal: Mapping[str, Any] | None,
    psi_star: np.ndarray,
    psi_measured: np.ndarray,
    severe_half_width_s: float,
) -> str:
    fig = Figure(figsize=(7.5, 3.4))
    ax = fig.subplots()
    ax.axvspan(-severe_half_width_s, severe_half_width_s, color=SEVERE_COLOUR, label="severe ψ")
    grid = np.linspace(-12.0, 12.0, 961)
    if natural is not None:
        ax.hist(
            natural,
            bins=np.arange(-12, 12.01, 0.5).tolist(),
            density=True,
            color="#9db4d0",
            alpha=0.7,
            label="naturalistic data",
        )
        density = NaturalisticDensity.fit(natural)
        ax.plot(
            grid,
            density.pdf(grid),
            color="#1f4e89",
            label=f"p: KDE, h* = {density.bandwidth_s:.2f} s",
        )
    if proposal and proposal.get("kind") == "normal":
        mu, sd = float(proposal["mean_s"]), float(proposal["std_s"])
        q = np.exp(-0.5 * ((grid - mu) / sd) ** 2) / (sd * math.sqrt(2 * math.pi))
        ax.plot(grid, q, color="#c0392b", label=f"q: N({mu:g}, {sd:g}²)")
    ymin = -0.04 * (ax.get_ylim()[1] or 1.0)
    ax.plot(psi_star, np.full(psi_star.size, ymin), "|", color="#c0392b", ms=12, label="ψ* of runs")
    ax.plot(
        psi_measured,
        np.full(psi_measured.size, 2 * ymin),
        "|",
        color="black",
        ms=12,
        label="measured ψ",
    )
    ax.set_xlabel("signed PET ψ (s)   (< 0: VUT yields, > 0: VUT first)")
    ax.set_ylabel("density (1/s)")
    ax.set_xlim(-12, 12)
    ax.legend(fontsize=7, loc="upper right")
    return _png(fig)


def _risk_chart(
    natural: np.ndarray | None,
    psi_star: np.ndarray,
    psi_measured: np.ndarray,
    m_s: float,
    n_s: float,
) -> str:
    fig = Figure(figsize=(7.5, 3.2))
    ax = fig.subplots()
    bins = np.linspace(0.0, 1.0, 11)
    centres = 0.5 * (bins[1:] + bins[:-1])
    width = 0.028
    series = []
    if natural is not None:
        series.append(("naturalistic data", risk_value(natural, m_s, n_s), "#1f4e89"))
    if psi_star.size:
        series.append(("requested r(ψ*)", risk_value(psi_star, m_s, n_s), "#c0392b"))
    if psi_measured.size:
        series.append(("measured r(ψ)", risk_value(psi_measured, m_s, n_s), "#333333"))
    for k, (label, r, colour) in enumerate(series):
        counts, _ = np.histogram(np.clip(r, 0.0, 1.0), bins=bins)
        share = counts / max(r.size, 1)
        severe = float(np.mean(r > SEVERE_RISK)) if r.size else 0.0
        ax.bar(
            centres + (k - (len(series) - 1) / 2) * width,
            share,
            width=width,
            color=colour,
            label=f"{label} (n = {r.size}; severe {severe:.2f})",
        )
    ax.axvline(SEVERE_RISK, color="#b03a2e", ls="--", lw=1)
    ax.text(SEVERE_RISK + 0.005, ax.get_ylim()[1] * 0.9, "severe: r > 0.85", fontsize=7)
    ax.set_xlabel("risk value r(ψ)")
    ax.set_ylabel("share of samples")
    ax.legend(fontsize=7, loc="upper left")
    return _png(fig)


def _pet_chart(runs: Sequence[Mapping[str, Any]]) -> str | None:
    curves = [(r, r["predicted_pet"]) for r in runs if r.get("predicted_pet")]
    if not curves:
        return None
    fig = Figure(figsize=(7.5, 3.2))
    ax = fig.subplots()
    for run, pred in curves:
        t = np.asarray(pred["t_s"], dtype=float)
        line = ax.plot(t - t[0], np.asarray(pred["pet_s"], dtype=float), lw=1, label=run["run_id"])
        if run.get("psi_target_s") is not None:
            ax.axhline(abs(float(run["psi_target_s"])), color=line[0].get_color(), ls=":", lw=0.8)
    # From a standstill the constant-speed prediction is huge: show the range that matters.
    targets = [abs(float(r["psi_target_s"])) for r in runs if r.get("psi_target_s") is not None]
    ax.set_ylim(-1.0, max(10.0, 2.0 * max(targets, default=0.0)))
    ax.set_xlabel("time since the first prediction (s)")
    ax.set_ylabel("predicted PET (s)")
    ax.set_title("PET over time per run (dotted: |ψ*|; axis cut at the top)", fontsize=9)
    if len(curves) <= 12:
        ax.legend(fontsize=6, ncol=2)
    return _png(fig)


def _speed_chart(records: Sequence[RunRecord]) -> str:
    target_ids = sorted({tid for r in records for tid in r.targets})
    fig = Figure(figsize=(7.5, 2.6 * (1 + len(target_ids))))
    axes = fig.subplots(1 + len(target_ids), 1, sharex=True, squeeze=False)[:, 0]
    for r in records:
        t = r.t_s - r.t_s[0]
        line = axes[0].plot(t, r.vut_speed_mps, lw=0.9, label=r.run_id)
        for ax, tid in zip(axes[1:], target_ids, strict=True):
            if tid in r.targets:
                ax.plot(t, r.targets[tid].speed_mps, lw=0.9, color=line[0].get_color())
    axes[0].set_ylabel("VUT speed (m/s)")
    for ax, tid in zip(axes[1:], target_ids, strict=True):
        ax.set_ylabel(f"{tid} speed (m/s)")
    axes[-1].set_xlabel("time since the run's start (s)")
    if len(records) <= 12:
        axes[0].legend(fontsize=6, ncol=2)
    return _png(fig)


# -- the document --------------------------------------------------------------------------


def _fmt(value: float | None, digits: int = 2, unit: str = "") -> str:
    if value is None:
        return "—"
    return f"{value:.{digits}f}{(' ' + unit) if unit else ''}"


def _mean(m: Mean | None, digits: int, unit: str) -> str:
    if m is None:
        return "—"
    se = f" ± {m.std_error:.{digits}f}" if m.std_error is not None else ""
    return f"{m.mean:.{digits}f}{se} {unit} (n = {m.n})"


def _rate(r: Rate | None) -> str:
    if r is None:
        return "—"
    return f"{r.rate:.2f} ({r.k}/{r.n}; {r.confidence:.0%} CI {r.ci_low:.2f}–{r.ci_high:.2f})"


def _estimate(e: Estimate | None) -> str:
    if e is None:
        return "—"
    text = (
        f"{e.value:.3f} ± {e.std_error:.3f} ({e.confidence:.0%} CI {e.ci_low:.3f}–{e.ci_high:.3f}, "
        f"{e.interval}; n = {e.n}, ESS = {e.effective_n:.1f}; self-normalised "
        f"{e.self_normalised_value:.3f})"
    )
    if e.effective_n < 0.5 * e.n:
        text += (
            ". Caution: the effective sample size is below half the runs; the estimate rests on "
            "a few large weights (docs/exposure.md, 'Which proposal for which estimate')"
        )
    return text


def _estimates(metrics: CampaignMetrics, m_s: float, n_s: float) -> tuple[Estimate | None, ...]:
    rows = [
        r for r in metrics.runs if r.valid and r.weight is not None and r.signed_pet_s is not None
    ]
    if len(rows) < 2:
        return None, None
    psi = np.array([r.signed_pet_s for r in rows], dtype=float)
    w = np.array([r.weight for r in rows], dtype=float)
    try:
        return severe_probability(psi, w, m_s=m_s, n_s=n_s), expected_risk(psi, w, m_s=m_s, n_s=n_s)
    except EstimateError:
        return None, None


def _table(rows: Sequence[Sequence[str]], header: Sequence[str]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in rows
    )
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


_CSS = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 60em; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.15em; margin-top: 1.6em; }
table { border-collapse: collapse; font-size: 0.85em; margin: 0.5em 0; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; vertical-align: top; }
th { background: #f1f3f5; }
.banner { padding: 0.6em 1em; border-radius: 4px; margin: 0.6em 0; }
.warn { background: #fff3cd; border: 1px solid #e0c36a; }
.note { background: #eef4fb; border: 1px solid #b8cde6; }
img { max-width: 100%; }
"""


def render_campaign_report(campaign: Mapping[str, Any]) -> str:
    """The report as an HTML string (no I/O)."""
    records = runs_from_campaign(campaign)
    risk = campaign.get("risk", {})
    m_s, n_s = float(risk.get("m_s", 6.0)), float(risk.get("n_s", 6.0))
    metrics = campaign_metrics(records, m_s=m_s, n_s=n_s)
    exposure = campaign.get("exposure", {})
    natural_info = exposure.get("naturalistic")
    natural = (
        _array(natural_info["signed_pet_s"], "exposure.naturalistic.signed_pet_s", shape=(None,))
        if natural_info and natural_info.get("signed_pet_s") is not None
        else None
    )
    proposal = exposure.get("proposal")
    psi_star = np.array([r.psi_target_s for r in records if r.psi_target_s is not None])
    psi_measured = np.array(
        [
            r.signed_pet_s
            for r, m in zip(records, metrics.runs, strict=True)
            if m.valid and r.signed_pet_s is not None
        ]
    )
    # |ψ| at which r = 0.85, for the shaded band (symmetric only when m = n).
    half = math.sqrt((1.0 - SEVERE_RISK) * m_s * n_s + ((m_s - n_s) / 2) ** 2)

    cid = str(campaign.get("campaign_id", "campaign"))
    banners = []
    if campaign.get("synthetic_runs"):
        banners.append(
            '<div class="banner warn"><b>Synthetic runs.</b> The runs in this report were made up '
            "to exercise the report; they are neither track tests nor simulator runs.</div>"
        )
    if natural_info:
        prov = str(natural_info.get("provenance", "unspecified"))
        cls = "note" if prov == "observed" else "warn"
        text = {
            "observed": "observed on real roads",
            "simulated": "simulated (traffic microsimulation), <b>not observed</b>",
            "synthetic": "synthetic (drawn from a made-up distribution), <b>not observed</b>",
        }.get(prov, "of unspecified provenance: <b>treat as not observed</b>")
        banners.append(
            f'<div class="banner {cls}">Naturalistic PET data: {text}. Source: '
            f"{html.escape(str(natural_info.get('source', '?')))}"
            f" ({natural.size if natural is not None else '?'} interactions).</div>"
        )

    severe_est, risk_est = _estimates(metrics, m_s, n_s)
    invalid = ", ".join(f"{k}: {v}" for k, v in metrics.invalid_by_reason.items()) or "none"
    hd = metrics.velocity_hausdorff
    summary = [
        ("runs (valid / all)", f"{metrics.n_valid} / {metrics.n_runs}"),
        ("invalid runs by reason", invalid),
        ("mean error of minimum PET |ψ − ψ*|", _mean(metrics.pet_error_s, 2, "s")),
        ("mean error of |ψ| against |ψ*|", _mean(metrics.pet_magnitude_error_s, 2, "s")),
        ("passing order as requested", _rate(metrics.order_match)),
        ("VUT max |jerk|, mean over runs", _mean(metrics.max_jerk_mean_mps3, 2, "m/s³")),
        ("VUT max |jerk|, largest", _fmt(metrics.max_jerk_max_mps3, 2, "m/s³")),
        (
            "targets' velocity Hausdorff distance (mean pairwise)",
            _fmt(metrics.velocity_hausdorff_mean, 3, "m/s")
            + "".join(
                f"; {tid}: median {s.median:.3f}, max {s.max:.3f} over {s.n_pairs} pairs"
                for tid, s in hd.items()
            ),
        ),
        ("severe-conflict rate (r > 0.85) among valid runs", _rate(metrics.severe)),
        ("collisions (footprint overlap, all runs)", str(metrics.collisions)),
        ("P(severe) under p (importance sampling, plain)", _estimate(severe_est)),
        ("E[r(ψ)] under p (importance sampling, plain)", _estimate(risk_est)),
    ]
    per_run = [
        (
            m.run_id,
            _fmt(m.psi_target_s),
            _fmt(_optional_float(run.get("psi_command_s"), f"runs[{i}].psi_command_s")),
            _fmt(_start_offset(run, i), 1),
            _fmt(m.weight, 3),
            _fmt(m.signed_pet_s),
            _fmt(m.pet_error.abs_error_s if m.pet_error else None),
            _fmt(m.risk),
            "—" if m.severe is None else ("yes" if m.severe else "no"),
            _fmt(m.max_abs_jerk_mps3),
            "—" if not m.collided else f"{', '.join(m.collided_with)} at {m.collision_t_s:.2f} s",
            "valid" if m.valid else "; ".join(text for _, text in m.validity.reasons),
        )
        for i, (m, run) in enumerate(zip(metrics.runs, campaign["runs"], strict=True))
    ]
    charts = [
        (
            "Signed PET: naturalistic density, proposal, requested and measured",
            _psi_chart(natural, proposal, psi_star, psi_measured, half),
        ),
        (
            "Risk distribution of the samples (cf. the paper's risk-distribution figure)",
            _risk_chart(natural, psi_star, psi_measured, m_s, n_s),
        ),
    ]
    pet_png = _pet_chart(campaign["runs"])
    if pet_png:
        charts.append(("PET over time", pet_png))
    charts.append(("Speed curves per run", _speed_chart(records)))
    meta = ", ".join(
        f"{k}: {html.escape(str(campaign[k]))}"
        for k in ("method", "mode", "scenario", "seed", "created")
        if k in campaign
    )
    proposal_text = html.escape(json.dumps(proposal)) if proposal else "—"
    calibration = campaign.get("calibration")
    spread_m = _optional_float(campaign.get("start_spread_m"), "start_spread_m") or 0.0
    calibration_text = html.escape(json.dumps(calibration)) if calibration else "none"
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>Campaign {html.escape(cid)}</title><style>{_CSS}</style></head><body>",
        f"<h1>Campaign {html.escape(cid)}</h1><p>{meta}</p>",
        *banners,
        f"<p>Proposal: {proposal_text}. Risk value r(ψ) with m = {m_s:g} s, n = {n_s:g} s; "
        f"severe when r &gt; {SEVERE_RISK} (|ψ| &lt; {half:.2f} s). "
        "Definitions: docs/metrics.md.</p>",
        f"<p>Calibration of the commanded ψ: {calibration_text} (docs/method.md §9). "
        f"Target starts spread by ± {spread_m:g} m around the one ψ* asks for "
        "(docs/exposure.md).</p>",
        "<h2>Summary</h2>",
        _table(summary, ("metric", "value")),
        "<h2>Runs</h2>",
        _table(
            per_run,
            (
                "run",
                "ψ* (s)",
                "ψ commanded (s)",
                "start Δ (m)",
                "weight p/q",
                "ψ (s)",
                "|ψ − ψ*| (s)",
                "r",
                "severe",
                "max |jerk| (m/s³)",
                "collision",
                "validity",
            ),
        ),
        *(
            f"<h2>{html.escape(title)}</h2><img alt='{html.escape(title)}' "
            f"src='data:image/png;base64,{png}'>"
            for title, png in charts
        ),
        "</body></html>",
    ]
    return "\n".join(parts)


def write_campaign_report(campaign_json: Mapping[str, Any], out_dir: str | Path) -> Path:
    """Write ``<out_dir>/<campaign_id>.html`` and return its path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    name = re.sub(r"[^A-Za-z0-9._-]+", "_", str(campaign_json.get("campaign_id", "campaign")))
    path = out / f"{name}.html"
    path.write_text(render_campaign_report(campaign_json), encoding="utf-8")
    return path


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 2:
        print("usage: python -m engine.report CAMPAIGN.json OUT_DIR", file=sys.stderr)
        return 2
    try:
        campaign = json.loads(Path(args[0]).read_text(encoding="utf-8"))
        path = write_campaign_report(campaign, args[1])
    except (OSError, json.JSONDecodeError, CampaignFileError) as exc:
        print(f"cannot write the report: {exc}", file=sys.stderr)
        return 1
    print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
