// The instructor page: sessions list and one session's report.
import { drawChart } from './chart.js';

const $ = id => document.getElementById(id);
const hash = new URLSearchParams(location.hash.slice(1));
let token = hash.get('token') || sessionStorage.getItem('excaval-token') || '';
$('token').value = hash.get('token') ? '' : token;

async function api(path) {
  const r = await fetch(path, { headers: { Authorization: `Bearer ${token}` } });
  if (!r.ok) throw new Error(`${r.status} ${(await r.json().catch(() => ({}))).message ?? ''}`);
  return r.headers.get('content-type')?.includes('json') ? r.json() : r.text();
}

async function listSessions() {
  const rows = await api('/api/sessions?limit=200');
  const body = $('sessions').querySelector('tbody');
  body.innerHTML = '';
  for (const s of rows) {
    const tr = document.createElement('tr');
    tr.className = 'pick';
    tr.dataset.session = s.id;
    tr.innerHTML = `<td>${new Date(s.started_ms).toLocaleString()}</td><td>${s.trainee_id}</td><td>${s.status}</td><td>${s.score ?? ''}</td><td>${s.expert ?? ''}</td><td>${s.seed}</td>`;
    tr.onclick = () => showReport(s.id);
    body.appendChild(tr);
  }
  $('list-section').classList.remove('hidden');
}

async function showReport(id) {
  const r = await api(`/api/sessions/${id}`);
  $('report-section').classList.remove('hidden');
  $('r-id').textContent = id.slice(0, 8);
  $('r-trainee').textContent = r.session.trainee_id;
  $('r-status').textContent = r.session.status;
  $('r-score').textContent = r.rubric.total.toFixed(0);
  $('r-time').textContent = r.time.toFixed(1);
  $('r-goals').textContent = r.goals.toFixed(0);
  $('r-breakdown').innerHTML = r.rubric.breakdown.length
    ? r.rubric.breakdown.map(d => `<tr><td>${d.metric}</td><td>${d.points}</td></tr>`).join('')
    : '<tr><td>no deductions</td></tr>';
  $('r-engine').innerHTML = Object.entries(r.engine).map(([n, e]) =>
    `<tr><td>${n}</td><td>${e.value.toFixed(1)} %</td><td>experts ${e.expert_range[0]}–${e.expert_range[1]} %</td><td class="verdict-${e.verdict}">${e.verdict}</td></tr>`).join('');
  const t = r.series.time;
  const pts = name => t.map((x, i) => [x, r.series[name][i]]);
  drawChart($('c-score'), { series: [{ points: pts('Current trainee score at that time') }], yMin: -100, yMax: 0, label: 'rubric score over time' });
  if (r.learned) {
    $('r-dynamic').textContent = r.learned.dynamic.toFixed(0);
    $('r-safety').textContent = r.learned.safety.toFixed(0);
    $('r-learned').textContent = r.learned.learned.toFixed(0);
    drawChart($('c-learned'), {
      series: [
        { points: r.learned.steps.map(p => [p.time, p.dynamic]), color: '#4fa3e0' },
        { points: r.learned.steps.map(p => [p.time, p.safety]), color: '#e0604f' },
      ],
      yMin: 0, yMax: 100, label: 'learned dynamic (blue) and safety (red) per second',
    });
  }
  const infractionEvents = r.events.filter(e => e.kind === 'infraction');
  drawChart($('c-infractions'), {
    series: [{ points: t.length ? [[t[0], 0], [t[t.length - 1], 0]] : [], color: '#334' }],
    yMin: 0, yMax: 1, label: `infractions on the timeline (${infractionEvents.length})`,
    markers: infractionEvents.map(e => ({ x: e.time, y: 0.5 })),
  });
  const bands = { 'Engine Torque Average': 'c-torque', 'Engine Average Power': 'c-power', 'Fuel Consumption Rate Average': 'c-fuel' };
  for (const [n, c] of Object.entries(bands)) {
    drawChart($(c), { series: [{ points: pts(n) }], band: r.engine[n].expert_range, yMin: 0, label: `${n} (%), expert band` });
  }
  $('r-events').innerHTML = r.events.map(e => `<tr><td>${e.time.toFixed(1)} s</td><td>${e.kind}</td><td>${JSON.stringify(e.detail.infraction ?? e.detail.event ?? e.detail.reason)}</td></tr>`).join('');
  $('r-csv').onclick = async ev => {
    ev.preventDefault();
    const csv = await api(`/api/sessions/${id}/csv`);
    const a = document.createElement('a');
    a.href = URL.createObjectURL(new Blob([csv], { type: 'text/csv' }));
    a.download = `${id}.csv`;
    a.click();
  };
}

$('auth').addEventListener('submit', async e => {
  e.preventDefault();
  token = $('token').value.trim();
  sessionStorage.setItem('excaval-token', token);
  try { await listSessions(); $('message').textContent = ''; } catch (err) { $('message').textContent = `Could not load sessions: ${err.message}`; }
});

(async () => {
  try {
    if (hash.get('session')) await showReport(hash.get('session'));
    else if (token) await listSessions();
  } catch (err) { $('message').textContent = `Could not load: ${err.message}`; }
})();
