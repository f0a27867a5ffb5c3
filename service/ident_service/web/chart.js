// A small convergence chart on <canvas>: one parameter's estimate against the samples seen,
// with its ±2σ band. No library: axes, ticks, band and line drawn with the 2D context.

const PAD = { left: 62, right: 20, top: 22, bottom: 26 };
const COLORS = { line: "#1f5fa8", band: "rgba(31, 95, 168, 0.18)", axis: "#666", grid: "#e4e4e4" };

/** "Nice" tick values covering [lo, hi]: steps of 1, 2 or 5 times a power of ten. */
export function ticks(lo, hi, count = 4) {
  if (!(hi > lo)) {
    return [lo];
  }
  const raw = (hi - lo) / count;
  const power = 10 ** Math.floor(Math.log10(raw));
  const step = [1, 2, 5, 10].map((m) => m * power).find((s) => s >= raw);
  const out = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) {
    out.push(Math.abs(v) < step * 1e-9 ? 0 : v);
  }
  return out;
}

function label(value) {
  const a = Math.abs(value);
  return a !== 0 && (a >= 1e4 || a < 1e-3) ? value.toExponential(1) : String(+value.toPrecision(4));
}

/** Tick labels of [lo, hi]: the values, or offsets from `base` when the span is too small a
 * part of the values to tell them apart in four digits (a converged estimate). */
function tickLabels(lo, hi) {
  const center = (lo + hi) / 2;
  if (hi - lo >= 1e-3 * Math.abs(center)) {
    return { base: 0, offsets: false, text: label };
  }
  return {
    base: +center.toPrecision(4),
    offsets: true,
    text: (d) => (d === 0 ? "0" : `${d > 0 ? "+" : "−"}${Math.abs(d).toExponential(1)}`),
  };
}

export class ConvergenceChart {
  /**
   * @param {HTMLCanvasElement} canvas
   * @param {string} title shown above the plot (the parameter's name and expression)
   */
  constructor(canvas, title) {
    this.canvas = canvas;
    this.title = title;
    this.points = []; // {n, value, std}
    this.total = null; // the samples of the whole stream: the x axis' end
  }

  /** Add the estimate after `n` samples (`std` may be null: no band). */
  push(n, value, std) {
    if (value === null || !Number.isFinite(value)) {
      return;
    }
    this.points.push({ n, value, std: Number.isFinite(std) ? std : null });
  }

  /** The y range: every value, and the bands of the later half (early bands are wide). */
  range() {
    const later = this.points.slice(Math.floor(this.points.length / 2));
    let lo = Math.min(...this.points.map((p) => p.value));
    let hi = Math.max(...this.points.map((p) => p.value));
    for (const p of later) {
      if (p.std !== null) {
        lo = Math.min(lo, p.value - 2 * p.std);
        hi = Math.max(hi, p.value + 2 * p.std);
      }
    }
    const margin = hi > lo ? 0.08 * (hi - lo) : Math.max(Math.abs(hi) * 0.05, 1e-9);
    return [lo - margin, hi + margin];
  }

  draw() {
    const canvas = this.canvas;
    const ratio = window.devicePixelRatio || 1;
    const width = canvas.clientWidth || 300;
    const height = canvas.clientHeight || 160;
    if (canvas.width !== Math.round(width * ratio)) {
      canvas.width = Math.round(width * ratio);
      canvas.height = Math.round(height * ratio);
    }
    const g = canvas.getContext("2d");
    g.setTransform(ratio, 0, 0, ratio, 0, 0);
    g.clearRect(0, 0, width, height);
    g.font = "12px system-ui, sans-serif";
    g.fillStyle = "#222";
    g.textAlign = "left";
    g.textBaseline = "top";
    g.fillText(this.title, PAD.left, 4);
    if (this.points.length === 0) {
      g.fillStyle = COLORS.axis;
      g.fillText("no estimate yet", PAD.left, height / 2);
      return;
    }
    const last = this.points[this.points.length - 1];
    const text = `${label(last.value)}${last.std !== null ? ` ± ${label(2 * last.std)}` : ""}`;
    g.textAlign = "right";
    g.fillText(text, width - PAD.right, 4);
    g.textAlign = "left";

    const [y0, y1] = this.range();
    const n0 = 0;
    const n1 = Math.max(this.total ?? last.n, last.n, 1);
    const plotW = width - PAD.left - PAD.right;
    const plotH = height - PAD.top - PAD.bottom;
    const x = (n) => PAD.left + ((n - n0) / (n1 - n0)) * plotW;
    const y = (v) => PAD.top + (1 - (v - y0) / (y1 - y0)) * plotH;

    // grid and tick labels
    g.strokeStyle = COLORS.grid;
    g.lineWidth = 1;
    g.fillStyle = COLORS.axis;
    g.textBaseline = "middle";
    g.textAlign = "right";
    const labels = tickLabels(y0, y1);
    for (const d of ticks(y0 - labels.base, y1 - labels.base)) { // offsets from the base
      const v = labels.base + d;
      g.beginPath();
      g.moveTo(PAD.left, y(v));
      g.lineTo(PAD.left + plotW, y(v));
      g.stroke();
      g.fillText(labels.text(d), PAD.left - 4, y(v));
    }
    if (labels.offsets) {
      g.textAlign = "left";
      g.textBaseline = "top";
      g.fillText(`offsets from ${label(labels.base)}`, PAD.left + 4, PAD.top + 3);
    }
    g.textAlign = "center";
    g.textBaseline = "top";
    for (const n of ticks(n0, n1)) {
      g.fillText(label(n), x(n), PAD.top + plotH + 4);
    }

    g.save();
    g.beginPath();
    g.rect(PAD.left, PAD.top, plotW, plotH);
    g.clip();
    // the ±2σ band
    const banded = this.points.filter((p) => p.std !== null);
    if (banded.length > 1) {
      g.fillStyle = COLORS.band;
      g.beginPath();
      banded.forEach((p, i) => (i ? g.lineTo : g.moveTo).call(g, x(p.n), y(p.value + 2 * p.std)));
      for (let i = banded.length - 1; i >= 0; i--) {
        g.lineTo(x(banded[i].n), y(banded[i].value - 2 * banded[i].std));
      }
      g.closePath();
      g.fill();
    }
    // the estimate
    g.strokeStyle = COLORS.line;
    g.lineWidth = 1.5;
    g.beginPath();
    this.points.forEach((p, i) => (i ? g.lineTo : g.moveTo).call(g, x(p.n), y(p.value)));
    g.stroke();
    if (this.points.length === 1) {
      g.fillStyle = COLORS.line;
      g.fillRect(x(last.n) - 2, y(last.value) - 2, 4, 4);
    }
    g.restore();

    g.strokeStyle = COLORS.axis;
    g.strokeRect(PAD.left, PAD.top, plotW, plotH);
  }
}
