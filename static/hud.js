// The trainee HUD: one WebSocket session (docs/protocol.md).
import { View } from './scene.js';
import { Input } from './input.js';
import { drawChart } from './chart.js';
import { el, row, fill } from './dom.js';

const $ = id => document.getElementById(id);
const view = new View($('view'));
const input = new Input();
let ws = null, seq = 0, paused = false, sendTimer = null, history = [], learnedHistory = [];
// The engine-speed dial of the session (welcome.engine_dial): its detents and
// the one the trainee chose, kept across restarts and reconnects.
let dial = null, dialIndex = null;
// The server's facts (GET /api/config): the expert rule and ranges, the
// engine's rated power. Until they arrive, nothing is claimed about experts.
let config = null;
const AVERAGES = ['Engine Torque Average', 'Engine Average Power', 'Fuel Consumption Rate Average'];
fetch('/api/config').then(r => r.json()).then(c => {
  config = c;
  const range = n => c.expert_ranges.find(r => r.metric === n);
  // Only the ranges the scorer has (ours reads torque and pace, not power or fuel).
  const shown = AVERAGES.map(range).map(r => r ? `${r.low.toFixed(0)}–${r.high.toFixed(0)}` : '—');
  $('averages-label').textContent = `Average torque (%) / power (%) / fuel (L/h) — experts ${shown.join(' / ')}`;
}).catch(() => {});

// The trained policies a trainee may watch drive a session (GET
// /api/policies; the instructor puts them in the server's policies folder).
// The choice is hidden when there are none.
const offered = new Map();
fetch('/api/policies').then(r => r.json()).then(p => {
  for (const x of p.policies ?? []) offered.set(x.name, x);
  const names = [...offered.keys()];
  fill($('policy'), names.map(n => { const o = el('option', null, n); o.value = n; return o; }));
  $('watch').classList.toggle('hidden', names.length === 0);
}).catch(() => {});

// What the trainee asked for, kept to reconnect after a dropped connection
// (and to start the same again); `pilot` names the policy when watching one.
let wanted = null, lastWanted = null, retries = 0, retryTimer = null, lastError = null;
// The policy driving this session (welcome.pilot): the HUD then sends no
// stick setpoints and turns no dial; keyboard and gamepad are ignored.
let piloted = null;

const counters = {
  'poles-touched': 'Number of poles touched', 'poles-fell': 'Number of poles that fell over',
  balls: 'Number of tennis balls knocked over by operator', restarts: 'Number of times user had to restart an arc',
  equipment: 'Number of equipment collisions', environment: 'Collisions with environment',
  goals: 'Exercise Number of goals met',
};

function send(msg) {
  if (ws && ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify({ v: 1, ...msg }));
}

function logEvent(time, text, cls) {
  const li = document.createElement('li');
  li.className = cls;
  li.textContent = `${time.toFixed(1)} s  ${text}`;
  $('events').prepend(li);
}

function onScore(m) {
  const x = m.metrics;
  $('score').textContent = m.rubric.total.toFixed(0);
  $('time').textContent = x['Exercise Time'].toFixed(1);
  for (const [id, name] of Object.entries(counters)) $(id).textContent = x[name].toFixed(0);
  $('rpm').textContent = x['Engine RPM (%)'].toFixed(0);
  const load = config ? 100 * x['Current Engine Power'] / config.rated_power_w : 0;
  $('load').textContent = load.toFixed(0);
  $('load-bar').style.width = `${Math.min(100, load)}%`;
  $('averages').textContent = AVERAGES.map(n => x[n].toFixed(1)).join(' / ');
  history.push([m.time, m.rubric.total]);
  drawChart($('score-chart'), { series: [{ points: history }], yMin: -100, yMax: 0, label: 'rubric score' });
  onLearned(m.learned);
}

// The learned scores of the latest model point, and what to change.
function onLearned(l) {
  if (!l) return;
  $('learned-dynamic').textContent = l.dynamic.toFixed(0);
  $('learned-safety').textContent = l.safety.toFixed(0);
  $('dynamic-bar').style.width = `${l.dynamic}%`;
  $('safety-bar').style.width = `${l.safety}%`;
  const advice = [l.dynamic_advice, l.safety_advice].filter(a => a);
  $('advice').textContent = advice.length ? advice.join(' · ') : 'on the expert line: keep going';
  const last = learnedHistory[learnedHistory.length - 1];
  if (!last || last[0] !== l.time) learnedHistory.push([l.time, l.dynamic, l.safety]);
  drawChart($('learned-chart'), {
    series: [{ points: learnedHistory.map(p => [p[0], p[1]]), color: '#4fa3e0' }, { points: learnedHistory.map(p => [p[0], p[2]]), color: '#e0604f' }],
    yMin: 0, yMax: 100, label: 'learned dynamic (blue) and safety (red)',
  });
}

function onEvent(m) {
  const e = m.event;
  if (e.type === 'infraction') logEvent(m.time, e.infraction.replaceAll('_', ' ') + (e.index !== null ? ` (${e.index})` : ''), 'infraction');
  else if (e.type === 'exercise') {
    const ev = e.event;
    if (ev.kind === 'gate_passed') view.markGate(ev.gate, 0x22cc55);
    if (ev.kind === 'arc_restarted') logEvent(m.time, `arc ${ev.arc} restarted (missed gate ${ev.expected_gate})`, 'infraction');
    else if (ev.kind === 'path_completed') logEvent(m.time, `path to gate ${ev.gate}: path score ${ev.path_score.toFixed(0)}`, 'exercise');
    else if (ev.kind === 'arc_completed') logEvent(m.time, `arc ${ev.arc} completed`, 'exercise');
    else logEvent(m.time, ev.kind.replaceAll('_', ' ') + (ev.gate !== undefined ? ` ${ev.gate}` : ''), 'exercise');
  }
}

function onSummary(m) {
  $('status').textContent = `session ${m.status}`;
  $('sum-status').textContent = m.status;
  $('sum-score').textContent = m.score.toFixed(0);
  const above = config ? config.expert_rule.expert_above.toFixed(0) : '';
  $('sum-expert').textContent = m.expert
    ? `expert level: course completed above ${above}`
    : m.status === 'completed' ? `not yet expert level (${above} or below)`
    : m.status === 'failed' ? 'exercise failed (too many poles touched)' : 'course not completed';
  const rows = Object.values(counters).concat(['Exercise Time', 'Engine Torque Average', 'Engine Average Power', 'Fuel Consumption Rate Average']);
  const learned = m.learned
    ? [row(['Learned dynamic / safety (0–100)', `${m.learned.dynamic.toFixed(0)} / ${m.learned.safety.toFixed(0)}`])]
    : [];
  const digits = n => (n.startsWith('Number') || n.startsWith('Coll') || n.startsWith('Exercise N') ? 0 : 1);
  fill($('sum-table'), learned.concat(rows.map(n => row([n, m.metrics[n].toFixed(digits(n))]))));
  // A restarted attempt's summary is followed by the next attempt's welcome.
  if (!m.restarting) $('summary').classList.remove('hidden');
}

// Why a connection closed, in words, from its close code (RFC 6455).
const CLOSED = {
  1000: 'the session ended', 1001: 'the server is stopping', 1002: 'a protocol error',
  1006: 'the connection dropped', 1008: 'not admitted', 1009: 'a message too large',
  1011: 'a server error', 1013: 'the server is full',
};

// After a dropped connection the HUD opens a new session (the dropped one
// is stored as interrupted); not after a normal end or a refusal.
function onClose(ev) {
  const why = CLOSED[ev.code] ?? `close code ${ev.code}`;
  $('status').textContent += ` · closed (${ev.code})`;
  if (ev.code === 1000 || ev.code === 1008 || !wanted) {
    if (ev.code === 1008) $('conn-message').textContent = `Not connected: ${lastError ?? why}.`;
    return;
  }
  const delay = Math.min(30, 2 ** retries);
  retries += 1;
  $('conn-message').textContent = `Connection lost: ${why}. Reconnecting in ${delay} s with a new session (the interrupted one is kept in your record).`;
  clearTimeout(retryTimer);
  retryTimer = setTimeout(() => connect(wanted), delay * 1000);
}

function connect(want) {
  wanted = want; lastWanted = want; lastError = null;
  // No setpoints at all for a session a policy drives (its welcome confirms).
  piloted = want.pilot ?? null;
  history = []; learnedHistory = []; seq = 0; paused = false;
  const url = `${location.protocol === 'https:' ? 'wss' : 'ws'}://${location.host}/ws`;
  if (ws) { ws.onclose = null; ws.close(); }
  ws = new WebSocket(url);
  $('status').textContent = 'connecting…';
  delete $('status').dataset.session;
  ws.onopen = () => {
    const hello = { type: 'hello', trainee_id: want.trainee, name: want.name, exercise: 'arc_swipe' };
    if (want.seed !== '') hello.seed = Number(want.seed);
    if (want.credential !== '') hello.credential = want.credential;
    if (want.pilot) hello.pilot = want.pilot;
    send(hello);
  };
  ws.onmessage = ev => {
    const m = JSON.parse(ev.data);
    switch (m.type) {
      case 'welcome':
        if (retries > 0) $('conn-message').textContent = `Reconnected: new session ${m.session_id.slice(0, 8)}.`;
        else $('conn-message').textContent = '';
        retries = 0;
        view.build(m);
        onWelcomePilot(m.pilot ?? null);
        onWelcomeDial(m.engine_dial);
        // Which models score this session (null: rubric only).
        $('scorer-models').textContent = m.scorer
          ? `scored by ${m.scorer.configuration} features, ${m.scorer.window}-point window at ${m.scorer.sample_rate_hz} Hz`
          : 'rubric only: no learned scorer';
        $('status').textContent = `session ${m.session_id.slice(0, 8)} · seed ${m.seed}`;
        $('status').dataset.session = m.session_id;
        $('report-link').href = `/instructor.html#session=${m.session_id}&token=${m.session_token}`;
        $('report-link').classList.remove('hidden');
        $('summary').classList.add('hidden');
        break;
      case 'state':
        view.update(m);
        $('joints').textContent = m.joints.map(j => j.angle.toFixed(3)).join('  ');
        break;
      case 'score': onScore(m); break;
      case 'event': onEvent(m); break;
      case 'summary': onSummary(m); if (!m.restarting) wanted = null; break;
      case 'error':
        lastError = m.message;
        logEvent(0, `error ${m.code}: ${m.message}`, 'infraction');
        // A hello the server refused without closing (a policy it does not
        // offer): no session opened; say why and stop.
        if (m.code === 'invalid' && !$('status').dataset.session) {
          wanted = null;
          ws.close();
          $('conn-message').textContent = `Not connected: ${m.message}.`;
        }
        break;
    }
  };
  ws.onclose = onClose;
  clearInterval(sendTimer);
  sendTimer = setInterval(() => {
    const [swing, boom, stick, bucket] = input.read();
    const steps = input.dialSteps();
    if (piloted) return;
    turnDial(steps);
    const msg = { type: 'setpoints', seq: ++seq, swing, boom, stick, bucket };
    if (dial) msg.engine_speed = dial.settings_rpm[dialIndex];
    send(msg);
  }, 1000 / 30);
}

// A piloted session says which policy drives it; the trainee's controls
// of the machine (sticks, dial) rest until a session they drive.
function onWelcomePilot(name) {
  piloted = name;
  $('pilot').textContent = name ? `driven by policy ${name}` : '';
  $('pilot').classList.toggle('hidden', !name);
  $('dial-down').disabled = $('dial-up').disabled = Boolean(name);
  // The policy turns the dial to the setting it was trained at.
  const rpm = offered.get(name)?.engine_speed;
  if (name) $('dial').textContent = rpm !== undefined ? rpm.toFixed(0) : 'policy';
}

// Turn the dial `steps` detents (clamped to its ends) and show the setting.
function turnDial(steps) {
  if (!dial || piloted) return;
  dialIndex = Math.max(0, Math.min(dial.settings_rpm.length - 1, dialIndex + steps));
  $('dial').textContent = dial.settings_rpm[dialIndex].toFixed(0);
}

function onWelcomeDial(d) {
  if (!d || !Array.isArray(d.settings_rpm) || !d.settings_rpm.length) return;
  const keep = dial && dialIndex !== null ? dial.settings_rpm[dialIndex] : d.default_rpm;
  dial = d;
  const i = d.settings_rpm.indexOf(keep);
  dialIndex = i >= 0 ? i : Math.max(0, d.settings_rpm.indexOf(d.default_rpm));
  turnDial(0);
}
$('dial-down').onclick = () => turnDial(-1);
$('dial-up').onclick = () => turnDial(1);

// What the form asks for; `pilot` when watching a policy.
function start(pilot) {
  clearTimeout(retryTimer);
  retries = 0;
  connect({ trainee: $('trainee').value, name: $('name').value, seed: $('seed').value.trim(), credential: $('credential').value.trim(), pilot });
  document.activeElement.blur();
}
$('connect').addEventListener('submit', e => { e.preventDefault(); start(null); });
$('watch-start').onclick = () => { if ($('connect').reportValidity() && $('policy').value) start($('policy').value); };
$('pause').onclick = () => { paused = !paused; send({ type: paused ? 'pause' : 'resume' }); $('pause').textContent = paused ? 'Resume' : 'Pause'; };
$('restart').onclick = () => { history = []; learnedHistory = []; send({ type: 'restart' }); };
$('end').onclick = () => send({ type: 'end' });
// The same again: drive, or watch the same policy.
$('again').onclick = () => (lastWanted?.pilot ? start(lastWanted.pilot) : $('connect').requestSubmit());
