// The trainee HUD: one WebSocket session (docs/protocol.md).
import { View } from './scene.js';
import { Input } from './input.js';
import { drawChart } from './chart.js';

const $ = id => document.getElementById(id);
const view = new View($('view'));
const input = new Input();
let ws = null, seq = 0, paused = false, sendTimer = null, history = [], learnedHistory = [];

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
  const load = 100 * x['Current Engine Power'] / 110000;
  $('load').textContent = load.toFixed(0);
  $('load-bar').style.width = `${Math.min(100, load)}%`;
  $('averages').textContent = [x['Engine Torque Average'], x['Engine Average Power'], x['Fuel Consumption Rate Average']].map(v => v.toFixed(1)).join(' / ');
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
    else logEvent(m.time, ev.kind.replaceAll('_', ' ') + (ev.gate !== undefined ? ` ${ev.gate}` : ''), 'exercise');
  }
}

function onSummary(m) {
  $('status').textContent = `session ${m.status}`;
  $('sum-status').textContent = m.status;
  $('sum-score').textContent = m.score.toFixed(0);
  $('sum-expert').textContent = m.expert
    ? 'expert level: course completed above −25'
    : m.status === 'completed' ? 'not yet expert level (−25 or below)' : 'course not completed';
  const rows = Object.values(counters).concat(['Exercise Time', 'Engine Torque Average', 'Engine Average Power', 'Fuel Consumption Rate Average']);
  const learned = m.learned
    ? `<tr><td>Learned dynamic / safety (0–100)</td><td>${m.learned.dynamic.toFixed(0)} / ${m.learned.safety.toFixed(0)}</td></tr>`
    : '';
  $('sum-table').innerHTML = learned + rows.map(n => `<tr><td>${n}</td><td>${m.metrics[n].toFixed(n.startsWith('Number') || n.startsWith('Coll') || n.startsWith('Exercise N') ? 0 : 1)}</td></tr>`).join('');
  $('summary').classList.remove('hidden');
}

function connect(trainee, name, seed) {
  history = []; learnedHistory = []; seq = 0; paused = false;
  const url = `${location.protocol === 'https:' ? 'wss' : 'ws'}://${location.host}/ws`;
  ws = new WebSocket(url);
  $('status').textContent = 'connecting…';
  ws.onopen = () => {
    const hello = { type: 'hello', trainee_id: trainee, name, exercise: 'arc_swipe' };
    if (seed !== '') hello.seed = Number(seed);
    send(hello);
  };
  ws.onmessage = ev => {
    const m = JSON.parse(ev.data);
    switch (m.type) {
      case 'welcome':
        view.build(m);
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
      case 'summary': onSummary(m); break;
      case 'error': logEvent(0, `error ${m.code}: ${m.message}`, 'infraction'); break;
    }
  };
  ws.onclose = ev => { $('status').textContent += ` · closed (${ev.code})`; };
  clearInterval(sendTimer);
  sendTimer = setInterval(() => {
    const [swing, boom, stick, bucket] = input.read();
    send({ type: 'setpoints', seq: ++seq, swing, boom, stick, bucket });
  }, 1000 / 30);
}

$('connect').addEventListener('submit', e => {
  e.preventDefault();
  connect($('trainee').value, $('name').value, $('seed').value.trim());
  document.activeElement.blur();
});
$('pause').onclick = () => { paused = !paused; send({ type: paused ? 'pause' : 'resume' }); $('pause').textContent = paused ? 'Resume' : 'Pause'; };
$('restart').onclick = () => { history = []; learnedHistory = []; send({ type: 'restart' }); };
$('end').onclick = () => send({ type: 'end' });
$('again').onclick = () => $('connect').requestSubmit();
