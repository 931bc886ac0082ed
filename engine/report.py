"""A campaign's report: one self-contained HTML file with its charts embedded as PNG.

``write_campaign_report(campaign, out_dir)`` reads a campaign file (engine.campaign_file, the
document docs/metrics.md describes in "The campaign file"), computes every metric with
``solver.metrics`` and the importance-sampling estimates with ``solver.exposure.estimate`` (so the
report and the metrics cannot disagree), and writes ``<campaign_id>.html`` from the template
templates/campaign_report.html (every value escaped): the provenance of the naturalistic data,
the summary table, the invalid runs with their reasons, the per-run table, and the charts (ψ
densities, the risk histogram naturalistic vs proposal vs measured as in the paper's figure,
PET over time and speed curves per run).  It opens in any browser, without the app.

From the shell: ``python -m engine.report CAMPAIGN.json OUT_DIR``.
"""

from __future__ import annotations

import base64
import io
import json
import math
import re
import sys
from collections.abc import Mapping, Sequence
from decimal import ROUND_HALF_UP, Decimal
from pathlib import Path
from typing import Any

import jinja2
import numpy as np
from matplotlib.figure import Figure

from engine.campaign_file import CampaignFile, CampaignFileError, CampaignRun, load_campaign_file
from solver.exposure.estimate import Estimate, EstimateError, expected_risk, severe_probability
from solver.exposure.kde import NaturalisticDensity
from solver.metrics import CampaignMetrics, Mean, Rate, RunRecord, campaign_metrics
from solver.risk import SEVERE_RISK, risk_value

_TEMPLATES = jinja2.Environment(
    loader=jinja2.PackageLoader("engine", "templates"),
    autoescape=True,
    undefined=jinja2.StrictUndefined,
    trim_blocks=True,
    lstrip_blocks=True,
)


def _campaign(campaign: CampaignFile | Mapping[str, Any]) -> CampaignFile:
    return campaign if isinstance(campaign, CampaignFile) else load_campaign_file(campaign)


def runs_from_campaign(campaign: CampaignFile | Mapping[str, Any]) -> list[RunRecord]:
    """The campaign's runs as ``RunRecord``s; CampaignFileError names the first bad field."""
    return [run.record() for run in _campaign(campaign).runs]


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


def _pet_chart(runs: Sequence[CampaignRun]) -> str | None:
    curves = [(r, r.predicted_pet) for r in runs if r.predicted_pet and r.predicted_pet.t_s]
    if not curves:
        return None
    fig = Figure(figsize=(7.5, 3.2))
    ax = fig.subplots()
    for run, pred in curves:
        t = np.asarray(pred.t_s, dtype=float)
        line = ax.plot(t - t[0], np.asarray(pred.pet_s, dtype=float), lw=1, label=run.run_id)
        if run.psi_target_s is not None:
            ax.axhline(abs(run.psi_target_s), color=line[0].get_color(), ls=":", lw=0.8)
    # From a standstill the constant-speed prediction is huge: show the range that matters.
    targets = [abs(r.psi_target_s) for r in runs if r.psi_target_s is not None]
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


def fixed(value: float, digits: int) -> str:
    """``value`` with ``digits`` decimals by the campaign page's rule (its ``formatValue``, i.e.
    JavaScript's ``toFixed``): the exact binary value rounded, ties away from zero.  Python's
    own ``f"{x:.2f}"`` breaks ties to even (2.125 → "2.12" where the page says "2.13"), so
    the report would disagree with the page in the last digit; the shared vectors
    (tests/vectors/format_fixed.json) hold both to one rule."""
    if value == 0.0:
        value = 0.0  # -0.0 prints as "0.00", as toFixed does
    return str(Decimal(value).quantize(Decimal(1).scaleb(-digits), rounding=ROUND_HALF_UP))


def _fmt(value: float | None, digits: int = 2, unit: str = "") -> str:
    if value is None:
        return "—"
    return f"{fixed(value, digits)}{(' ' + unit) if unit else ''}"


def _mean(m: Mean | None, digits: int, unit: str) -> str:
    if m is None:
        return "—"
    se = f" ± {fixed(m.std_error, digits)}" if m.std_error is not None else ""
    return f"{fixed(m.mean, digits)}{se} {unit} (n = {m.n})"


def _rate(r: Rate | None) -> str:
    if r is None:
        return "—"
    return (
        f"{fixed(r.rate, 2)} ({r.k}/{r.n}; {r.confidence:.0%} CI "
        f"{fixed(r.ci_low, 2)}–{fixed(r.ci_high, 2)})"
    )


def yes_no(value: bool | None) -> str:
    """The one wording of a yes/no cell, the campaign page's too: "—" only when not measured."""
    return "—" if value is None else ("yes" if value else "no")


# The calibration's settings (solver/calibration.py, PetCalibration.describe), in words.
CALIBRATION_LABELS: dict[str, tuple[str, str]] = {
    "kind": ("method", ""),
    "bandwidth_s": ("kernel width over commands", "s"),
    "prior_runs": ("weight of the prior 'no bias'", "runs"),
    "regime_s": ("largest residual taken as a bias (and largest shift)", "s"),
    "floor_s": ("smallest |ψ commanded| for a request at or above it", "s"),
    "refusal_step_s": ("step beyond the largest refused command", "s"),
}


def calibration_rows(calibration: Mapping[str, Any] | None) -> list[tuple[str, str]]:
    """The calibration as (setting, value) rows; a setting without a label keeps its key."""
    if not calibration:
        return []
    rows = []
    for key, value in calibration.items():
        label, unit = CALIBRATION_LABELS.get(key, (key, ""))
        text = f"{value:g}" if isinstance(value, int | float) else str(value)
        rows.append((label, f"{text} {unit}".strip()))
    return rows


def _verdict(run: CampaignRun) -> str:
    v = run.verdict
    if v is None or (v.verdict is None and not v.comment):
        return "—"
    text: str = v.verdict or "no verdict"
    if v.comment:
        text += f": {v.comment}"
    return text + (f" ({v.by})" if v.by else "")


def _verdict_count(runs: Sequence[CampaignRun]) -> str:
    passed = sum(1 for r in runs if r.verdict is not None and r.verdict.verdict == "pass")
    failed = sum(1 for r in runs if r.verdict is not None and r.verdict.verdict == "fail")
    return f"{passed} pass, {failed} fail, {len(runs) - passed - failed} not judged"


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


RUN_COLUMNS = (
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
    "verdict",
)


def render_campaign_report(
    campaign: CampaignFile | Mapping[str, Any], *, metrics: CampaignMetrics | None = None
) -> str:
    """The report as an HTML string (no I/O).

    ``metrics``: the campaign's metrics as measured from its full-precision records (the API
    passes those its campaign page shows).  Without them they are measured from the file,
    whose tracks are rounded to 3 decimals: a jerk, a third derivative, then differs from the
    full-precision one in its second decimal."""
    file = _campaign(campaign)
    records = [run.record() for run in file.runs]
    m_s, n_s = file.risk.m_s, file.risk.n_s
    if metrics is None:
        metrics = campaign_metrics(records, m_s=m_s, n_s=n_s)
    # A fixed-ψ* campaign draws nothing from the naturalistic data: neither their banner nor
    # their density belongs in its report.
    natural_info = None if file.mode == "fixed" else file.exposure.naturalistic
    natural = (
        None
        if natural_info is None or natural_info.signed_pet_s is None
        else np.asarray(natural_info.signed_pet_s, dtype=float)
    )
    proposal = file.exposure.proposal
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
        ("operators' verdicts", _verdict_count(file.runs)),
        ("P(severe) under p (importance sampling, plain)", _estimate(severe_est)),
        ("E[r(ψ)] under p (importance sampling, plain)", _estimate(risk_est)),
    ]
    per_run = [
        (
            m.run_id,
            _fmt(m.psi_target_s),
            _fmt(run.psi_command_s),
            _fmt(None if run.sample is None else run.sample.start_offset_m, 1),
            _fmt(m.weight, 3),
            _fmt(m.signed_pet_s),
            _fmt(m.pet_error.abs_error_s if m.pet_error else None),
            _fmt(m.risk),
            yes_no(m.severe),
            _fmt(m.max_abs_jerk_mps3),
            "no"
            if not m.collided
            else f"yes: {', '.join(m.collided_with)} at {_fmt(m.collision_t_s)} s",
            "valid" if m.valid else "; ".join(text for _, text in m.validity.reasons),
            _verdict(run),
        )
        for m, run in zip(metrics.runs, file.runs, strict=True)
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
    pet_png = _pet_chart(file.runs)
    if pet_png:
        charts.append(("PET over time", pet_png))
    charts.append(("Speed curves per run", _speed_chart(records)))
    meta = {
        "method": file.method,
        "mode": file.mode,
        "scenario": file.scenario,
        "seed": file.seed,
        "created": file.created,
    }
    return _TEMPLATES.get_template("campaign_report.html").render(
        file=file,
        meta=", ".join(f"{k}: {v}" for k, v in meta.items() if v is not None),
        natural=natural_info,
        natural_count="?" if natural is None else natural.size,
        proposal_text=_proposal_text(proposal),
        calibration=calibration_rows(file.calibration),
        spread_m=file.start_spread_m or 0.0,
        m_s=m_s,
        n_s=n_s,
        severe_risk=SEVERE_RISK,
        half=half,
        summary=summary,
        run_columns=RUN_COLUMNS,
        per_run=per_run,
        charts=charts,
    )


def _proposal_text(proposal: Mapping[str, Any] | None) -> str:
    if not proposal:
        return "—"
    if proposal.get("kind") == "normal":
        return f"normal q = N({proposal['mean_s']:g} s, ({proposal['std_s']:g} s)²)"
    return ", ".join(f"{k}: {v}" for k, v in proposal.items())


def write_campaign_report(campaign: CampaignFile | Mapping[str, Any], out_dir: str | Path) -> Path:
    """Write ``<out_dir>/<campaign_id>.html`` and return its path."""
    file = _campaign(campaign)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{re.sub(r'[^A-Za-z0-9._-]+', '_', file.campaign_id)}.html"
    path.write_text(render_campaign_report(file), encoding="utf-8")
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
