// A small line chart on a canvas: series of [x, y], optional shaded band.
export function drawChart(canvas, { series, band = null, yMin = null, yMax = null, markers = [], label = '' }) {
  const dpr = window.devicePixelRatio || 1;
  const w = canvas.clientWidth, h = canvas.clientHeight;
  canvas.width = w * dpr; canvas.height = h * dpr;
  const g = canvas.getContext('2d');
  g.scale(dpr, dpr);
  g.clearRect(0, 0, w, h);
  const pts = series.flatMap(s => s.points);
  if (pts.length === 0) return;
  const xs = pts.map(p => p[0]), ys = pts.map(p => p[1]).concat(band ? band : []);
  const x0 = Math.min(...xs), x1 = Math.max(...xs, x0 + 1e-9);
  const y0 = yMin ?? Math.min(...ys), y1 = yMax ?? Math.max(...ys, y0 + 1e-9);
  const pad = 24;
  const X = x => pad + (x - x0) / (x1 - x0) * (w - 2 * pad);
  const Y = y => h - pad + (y - y0) / (y1 - y0) * (2 * pad - h);
  if (band) {
    g.fillStyle = 'rgba(76, 175, 125, 0.2)';
    g.fillRect(pad, Y(band[1]), w - 2 * pad, Y(band[0]) - Y(band[1]));
  }
  g.strokeStyle = '#334'; g.beginPath(); g.moveTo(pad, pad / 2); g.lineTo(pad, h - pad); g.lineTo(w - pad / 2, h - pad); g.stroke();
  g.fillStyle = '#8a97a8'; g.font = '10px sans-serif';
  g.fillText(y1.toFixed(0), 2, Y(y1) + 4); g.fillText(y0.toFixed(0), 2, Y(y0));
  g.fillText(label, pad + 4, 10);
  for (const s of series) {
    g.strokeStyle = s.color || '#f0b429'; g.lineWidth = 1.5; g.beginPath();
    s.points.forEach(([x, y], i) => (i ? g.lineTo(X(x), Y(y)) : g.moveTo(X(x), Y(y))));
    g.stroke();
  }
  for (const m of markers) {
    g.fillStyle = m.color || '#e0604f';
    g.beginPath(); g.arc(X(m.x), Y(m.y ?? y0), 3, 0, Math.PI * 2); g.fill();
  }
}
