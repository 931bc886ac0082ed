import { useEffect, useRef } from "react";
import uPlot from "uplot";
import "uplot/dist/uPlot.min.css";
import type { ParticipantColours } from "../live/drawMap";
import { startRedrawLoop } from "../live/redrawLoop";
import { type LiveStore, SPEED_WINDOW_S } from "../live/store";

interface Props {
  store: LiveStore;
  colours: ParticipantColours;
}

const HEIGHT_PX = 220;

/**
 * Speed of every participant over the last {@link SPEED_WINDOW_S} seconds (backend time).
 * One uPlot instance for the component's life: new participants are added as series, data
 * is replaced at most at 20 Hz, inside an animation frame. The right edge is "now", so a participant
 * that stops reporting visibly falls behind instead of looking current.
 */
export function SpeedChart({ store, colours }: Props) {
  const wrapRef = useRef<HTMLDivElement>(null);

  useEffect(() => {
    const wrap = wrapRef.current;
    if (!wrap) return;
    let xMax = store.serverNow();
    const ids: string[] = [];
    const opts: uPlot.Options = {
      width: Math.max(200, wrap.clientWidth),
      height: HEIGHT_PX,
      legend: { live: false },
      cursor: { show: false },
      scales: {
        x: { time: true, range: () => [xMax - SPEED_WINDOW_S, xMax] },
        y: { range: (_u, _min, max) => [0, Math.max(5, Math.ceil((max ?? 0) + 0.5))] },
      },
      axes: [{}, { label: "speed (m/s)", size: 50 }],
      series: [{}],
    };
    const chart = new uPlot(opts, [[]], wrap);

    const draw = () => {
      for (const track of store.vehicles.values()) {
        if (!ids.includes(track.id)) {
          ids.push(track.id);
          chart.addSeries({
            label: track.id,
            stroke: colours.of(track.id, track.role),
            width: 1.5,
            spanGaps: false,
          });
        }
      }
      xMax = store.serverNow();
      const tMin = xMax - SPEED_WINDOW_S;
      const tables: uPlot.AlignedData[] = ids.map((id) => {
        const track = store.vehicles.get(id);
        return track ? track.speed.toArrays(tMin) : [[], []];
      });
      chart.setData(tables.length > 0 ? uPlot.join(tables) : [[]]);
    };
    const loop = startRedrawLoop(store, draw);

    const ro = new ResizeObserver(() => {
      chart.setSize({ width: Math.max(200, wrap.clientWidth), height: HEIGHT_PX });
    });
    ro.observe(wrap);
    return () => {
      loop.stop();
      ro.disconnect();
      chart.destroy();
    };
  }, [store, colours]);

  return <div className="speed-chart" ref={wrapRef} data-testid="speed-chart" />;
}
