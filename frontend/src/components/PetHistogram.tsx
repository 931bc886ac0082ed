import { type Bin, histogram } from "../lib/histogram";
import { symmetricPetRange } from "../lib/psi";
import { type RiskShape, riskBand, SEVERE_FILL, SEVERE_RISK } from "../lib/risk";

interface Props {
  /** ψ* of every run of the campaign (s). */
  requested: number[];
  /** Measured signed PET of every valid measured run (s). */
  measured: number[];
  /** The m and n of the campaign's risk value (the API's), for the severe band. */
  risk: RiskShape;
  binS?: number;
}

const W = 560;
const H = 170;
const PAD = { left: 34, right: 8, top: 8, bottom: 28 };

/**
 * Requested ψ* against measured ψ of a campaign's runs, binned, with the severe band
 * (r(ψ) > 0.85) shaded: the campaign page's version of the report's PET figure. The sign says
 * who passed first (> 0: the VUT).
 */
export function PetHistogram({ requested, measured, risk, binS = 0.5 }: Props) {
  const [severeLo, severeHi] = riskBand(SEVERE_RISK, risk.m_s, risk.n_s);
  const [lo, hi] = symmetricPetRange([...requested, ...measured]);
  const req = histogram(requested, lo, hi, binS);
  const got = histogram(measured, lo, hi, binS);
  const top = Math.max(1, ...[...req.bins, ...got.bins].map((b) => b.count));
  const x = (psi: number) => PAD.left + ((psi - lo) / (hi - lo)) * (W - PAD.left - PAD.right);
  const y = (n: number) => H - PAD.bottom - (n / top) * (H - PAD.top - PAD.bottom);
  const barW = (x(lo + binS) - x(lo)) / 2 - 0.5;
  const ticks: number[] = [];
  for (let t = lo; t <= hi; t += 2) ticks.push(t);
  // Each bin holds a requested bar on its left half and a measured one on its right.
  const bars = (bins: Bin[], kind: string, dx: number, fill: string) =>
    bins
      .filter((b) => b.count > 0)
      .map((b) => (
        <rect
          key={`${kind}${b.from}`}
          data-testid={`pet-histogram-${kind}`}
          data-bin={b.from}
          data-count={b.count}
          x={x(b.from) + dx}
          y={y(b.count)}
          width={barW}
          height={y(0) - y(b.count)}
          fill={fill}
        />
      ));
  const severeInBand = measured.filter((v) => v > severeLo && v < severeHi).length;
  return (
    <figure className="pet-histogram" data-testid="pet-histogram">
      <svg
        viewBox={`0 0 ${W} ${H}`}
        role="img"
        aria-label={`ψ* of ${requested.length} runs and measured ψ of ${measured.length}, ${severeInBand} of them severe`}
      >
        <rect
          x={x(severeLo)}
          y={PAD.top}
          width={x(severeHi) - x(severeLo)}
          height={H - PAD.top - PAD.bottom}
          fill={SEVERE_FILL}
        />
        {bars(req.bins, "requested", 0.5, "rgba(134, 142, 150, 0.8)")}
        {bars(got.bins, "measured", barW + 1, "rgba(25, 113, 194, 0.9)")}
        <line x1={PAD.left} x2={W - PAD.right} y1={y(0)} y2={y(0)} stroke="currentColor" />
        {ticks.map((t) => (
          <text key={t} x={x(t)} y={H - PAD.bottom + 14} textAnchor="middle" fontSize="10">
            {t}
          </text>
        ))}
        <text x={W / 2} y={H - 2} textAnchor="middle" fontSize="10">
          signed PET ψ (s); shaded: severe, r &gt; {SEVERE_RISK}
        </text>
        <text x={4} y={PAD.top + 8} fontSize="10">
          {top}
        </text>
      </svg>
      <figcaption className="muted">
        <span className="swatch requested" /> requested ψ* ({requested.length} runs){" "}
        <span className="swatch measured" /> measured ψ ({measured.length} valid runs)
      </figcaption>
    </figure>
  );
}
