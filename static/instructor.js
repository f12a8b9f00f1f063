// The instructor page: enrolment, the sessions list and one session's report.
import { drawChart } from './chart.js';
import { el, row, fill } from './dom.js';

const $ = id => document.getElementById(id);
const hash = new URLSearchParams(location.hash.slice(1));
let token = hash.get('token') || sessionStorage.getItem('excaval-token') || '';
$('token').value = hash.get('token') ? '' : token;

async function api(path, init = {}) {
  const r = await fetch(path, { ...init, headers: { Authorization: `Bearer ${token}`, ...(init.headers ?? {}) } });
  if (!r.ok) throw new Error(`${r.status} ${(await r.json().catch(() => ({}))).message ?? ''}`);
  return r.headers.get('content-type')?.includes('json') ? r.json() : r.text();
}

// A credential is shown once, here, for the instructor to hand over.
function showCredential(e) {
  fill($('enrol-result'), [
    'Credential for ', el('b', null, e.id), ` (${e.name}): `, el('code', 'credential', e.credential),
    ' — give it to the trainee now; it is not shown again.',
  ]);
}

async function listTrainees() {
  const rows = await api('/api/trainees');
  fill($('trainees').querySelector('tbody'), rows.map(t => {
    const again = el('button', null, t.enrolled ? 'new credential' : 'enrol');
    again.type = 'button';
    again.onclick = async () => {
      try {
        showCredential(t.enrolled
          ? await api(`/api/trainees/${encodeURIComponent(t.id)}/credential`, { method: 'POST' })
          : await api('/api/trainees', { method: 'POST', body: JSON.stringify({ id: t.id, name: t.name }) }));
        await listTrainees();
      } catch (err) { $('enrol-result').textContent = `Could not issue a credential: ${err.message}`; }
    };
    const tr = row([t.id, t.name, t.sessions, t.enrolled ? 'yes' : 'no']);
    tr.append(el('td', null, again));
    return tr;
  }));
}

async function listSessions() {
  const rows = await api('/api/sessions?limit=200');
  fill($('sessions').querySelector('tbody'), rows.map(s => {
    const tr = row([new Date(s.started_ms).toLocaleString(), s.trainee_id, s.status, s.score ?? '', s.expert ?? '', s.seed]);
    tr.className = 'pick';
    tr.dataset.session = s.id;
    tr.onclick = () => showReport(s.id);
    return tr;
  }));
  $('list-section').classList.remove('hidden');
}

// An imported session's own score (its file's) beside ours, and what the
// file cannot judge; hidden for every other session.
function showFileScore(f, ours) {
  $('r-file').classList.toggle('hidden', !f);
  if (!f) return fill($('r-file'), []);
  const apart = f.difference === 0
    ? ' — it agrees with ours.'
    : ` — ${Math.abs(f.difference).toFixed(0)} points ${f.difference < 0 ? 'below' : 'above'} ours (${ours.toFixed(0)}).`;
  fill($('r-file'), [
    "Imported: the file's own score ", el('b', 'file-score', f.score.toFixed(0)), apart,
    ...(f.not_judged.length
      ? [' Rules we cannot judge from this file (their metrics are not in it): ', el('span', 'not-judged', f.not_judged.join('; ')), '.']
      : []),
  ]);
}

async function showReport(id) {
  const r = await api(`/api/sessions/${encodeURIComponent(id)}`);
  $('report-section').classList.remove('hidden');
  $('r-id').textContent = id.slice(0, 8);
  $('r-trainee').textContent = r.session.trainee_id;
  $('r-status').textContent = r.session.status;
  $('r-score').textContent = r.rubric.total.toFixed(0);
  $('r-time').textContent = r.time.toFixed(1);
  $('r-goals').textContent = r.goals.toFixed(0);
  showFileScore(r.file_score, r.rubric.total);
  fill($('r-breakdown'), r.rubric.breakdown.length
    ? r.rubric.breakdown.map(d => row([d.metric, d.points]))
    : [row(['no deductions'])]);
  fill($('r-engine'), Object.entries(r.engine).map(([n, e]) => row(
    [n, `${e.value.toFixed(1)} ${e.unit}`, `experts ${e.expert_range[0].toFixed(1)}–${e.expert_range[1].toFixed(1)} ${e.unit} (${e.source})`, e.verdict],
    [null, null, null, `verdict-${e.verdict}`])));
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
    // The scorer's ranges only where it has one (ours reads torque and pace, not power or fuel).
    const band = r.engine[n]?.expert_range ?? null;
    drawChart($(c), { series: [{ points: pts(n) }], band, yMin: 0, label: band ? `${n} (%), expert band` : `${n} (%)` });
  }
  fill($('r-events'), r.events.map(e => row([`${e.time.toFixed(1)} s`, e.kind, JSON.stringify(e.detail.infraction ?? e.detail.event ?? e.detail.reason)])));
  $('r-csv').onclick = async ev => {
    ev.preventDefault();
    const csv = await api(`/api/sessions/${encodeURIComponent(id)}/csv`);
    const a = document.createElement('a');
    a.href = URL.createObjectURL(new Blob([csv], { type: 'text/csv' }));
    a.download = `${id}.csv`;
    a.click();
  };
}

async function loadAll() {
  await listSessions();
  await listTrainees();
  $('enrol-section').classList.remove('hidden');
}

$('auth').addEventListener('submit', async e => {
  e.preventDefault();
  token = $('token').value.trim();
  sessionStorage.setItem('excaval-token', token);
  try { await loadAll(); $('message').textContent = ''; } catch (err) { $('message').textContent = `Could not load sessions: ${err.message}`; }
});

$('enrol').addEventListener('submit', async e => {
  e.preventDefault();
  try {
    showCredential(await api('/api/trainees', {
      method: 'POST', headers: { 'Content-Type': 'application/json' },
      body: JSON.stringify({ id: $('enrol-id').value.trim(), name: $('enrol-name').value.trim() }),
    }));
    await listTrainees();
  } catch (err) { $('enrol-result').textContent = `Could not enrol: ${err.message}`; }
});

(async () => {
  try {
    if (hash.get('session')) await showReport(hash.get('session'));
    else if (token) await loadAll();
  } catch (err) { $('message').textContent = `Could not load: ${err.message}`; }
})();
