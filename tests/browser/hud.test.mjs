// The HUD and the instructor page in a real browser: Debian's chromium,
// headless, driven by playwright-core against a server this test starts
// (closed enrolment, as deployed), with the fixture policy of
// tests/data/policies/ on offer. Screenshots go to artifacts/ (ignored).
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { spawn, execFileSync } from 'node:child_process';
import { mkdtempSync, mkdirSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { createInterface } from 'node:readline';
import { chromium } from 'playwright-core';

const root = new URL('../..', import.meta.url).pathname;
const bin = process.env.EXCAVAL_BIN ?? join(root, 'target/debug/excaval');
const shots = join(root, 'artifacts');
const TOKEN = 'browser-test-token';
let server, base, browser, dir;

// Start the server on `addr` (port 0: any) and resolve with its address.
function startServer(addr) {
  server = spawn(bin, ['serve', '--addr', addr, '--db', join(dir, 'x.db'), '--instructor-token', TOKEN,
    '--static', join(root, 'static'), '--vendor', join(root, 'node_modules'),
    '--policies', join(root, 'tests/data/policies')], { stdio: ['ignore', 'ignore', 'pipe'] });
  return new Promise((resolve, reject) => {
    const lines = createInterface({ input: server.stderr });
    lines.on('line', l => { const m = l.match(/addr=(\S+)/); if (m) resolve(m[1]); });
    server.on('exit', c => reject(new Error(`server exited ${c}`)));
  });
}

before(async () => {
  mkdirSync(shots, { recursive: true });
  dir = mkdtempSync(join(tmpdir(), 'excaval-hud-'));
  base = `http://${await startServer('127.0.0.1:0')}`;
  browser = await chromium.launch({
    executablePath: process.env.CHROMIUM ?? '/usr/bin/chromium',
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-background-networking', '--disable-quic',
      '--no-first-run', '--disable-component-update', '--disable-sync', '--enable-unsafe-swiftshader', '--use-angle=swiftshader'],
  });
});

after(async () => {
  await browser?.close();
  server?.kill('SIGTERM');
});

// A page that records script errors and Content-Security-Policy violations.
async function watchedPage() {
  const page = await browser.newPage({ viewport: { width: 1280, height: 800 } });
  const errors = [];
  page.on('pageerror', e => errors.push(String(e)));
  page.on('console', m => { if (m.type() === 'error' && /Content Security Policy/i.test(m.text())) errors.push(m.text()); });
  return { page, errors };
}

// Enrol a trainee on the instructor page; the credential it shows.
async function enrolOnPage(page, id, name) {
  await page.goto(base + '/instructor.html');
  await page.fill('#token', TOKEN);
  await page.click('#auth button');
  await page.waitForSelector('#enrol-section:not(.hidden)');
  await page.fill('#enrol-id', id);
  await page.fill('#enrol-name', name);
  await page.click('#enrol button');
  await page.waitForSelector('#enrol-result code.credential');
  return (await page.textContent('#enrol-result code.credential')).trim();
}

async function startSession(page, id, credential, seed) {
  await page.goto(base + '/');
  await page.fill('#trainee', id);
  await page.fill('#credential', credential);
  await page.fill('#seed', String(seed));
  await page.click('#start');
  await page.waitForFunction(s => document.querySelector('#status').textContent.includes(`seed ${s}`), seed);
}

test('an enrolled trainee drives with the keyboard, hits a pole, ends, and reads the report', async () => {
  const { page, errors } = await watchedPage();
  const credential = await enrolOnPage(page, 'browser-1', 'Browser One');
  assert.match(credential, /^[0-9A-Z]{5}-[0-9A-Z]{5}$/);

  // Without the credential the HUD says why and does not retry.
  await page.goto(base + '/');
  await page.fill('#trainee', 'browser-1');
  await page.click('#start');
  await page.waitForFunction(() => document.querySelector('#conn-message').textContent.includes('Not connected'));

  await startSession(page, 'browser-1', credential, 4);
  await page.waitForFunction(() => document.querySelector('#joints').textContent !== '–');
  const before = await page.textContent('#joints');
  const swing0 = Number(before.trim().split(/\s+/)[0]);

  // The engine-speed dial: two detents down from the default 1,800 rpm; the
  // engine (started a couple of seconds into the session) settles there.
  await page.waitForFunction(() => document.querySelector('#dial').textContent === '1800');
  await page.keyboard.press('[');
  await page.keyboard.press('[');
  await page.waitForFunction(() => document.querySelector('#dial').textContent === '1356');
  await page.waitForFunction(() => Math.abs(Number(document.querySelector('#rpm').textContent) - 1356) < 30, null, { timeout: 15000 });

  // Hold D: swing right, the long way round to the course (its gates lie
  // counter-clockwise of the front): with seed 4 the bucket meets a pole
  // within a few seconds.
  await page.keyboard.down('d');
  await page.waitForFunction(() => Number(document.querySelector('#poles-touched').textContent) >= 1, null, { timeout: 15000 });
  const after = await page.textContent('#joints');
  const swing1 = Number(after.trim().split(/\s+/)[0]);
  assert.ok(swing1 < swing0 - 0.05, `the machine swung right: ${swing0} → ${swing1}`);
  // The learned scores arrive once a second. A first touch costs nothing
  // (the experts the safety model learnt from touch a pole now and then):
  // swinging on through the poles does cost, and the HUD says why, in
  // learned-score points.
  await page.waitForFunction(() => Number(document.querySelector('#learned-safety').textContent) < 100, null, { timeout: 20000 });
  await page.keyboard.up('d');
  await page.waitForFunction(() => document.querySelector('#advice').textContent.includes('learned safety score'), null, { timeout: 10000 });
  assert.ok(Number.isFinite(Number(await page.textContent('#learned-dynamic'))));
  // The HUD names the models behind the learned scores (welcome.scorer).
  assert.match(await page.textContent('#scorer-models'), /^scored by \w+ features, 32-point window at 1 Hz$/);
  await page.screenshot({ path: join(shots, 'hud-driving.png') });

  await page.click('#end');
  await page.waitForSelector('#summary:not(.hidden)');
  assert.equal(await page.textContent('#sum-status'), 'ended');
  assert.ok((await page.$$('#sum-table tr')).length > 5, 'the summary table is filled');
  await page.screenshot({ path: join(shots, 'hud-summary.png') });

  // The HUD's own report link carries the session token: it reads this report only.
  const href = await page.getAttribute('#report-link', 'href');
  await page.goto(base + href);
  await page.waitForFunction(() => document.querySelector('#r-status').textContent === 'ended', null, { timeout: 10000 });
  assert.ok(Number(await page.textContent('#r-score')) <= -2, 'the touch cost rubric points');
  assert.ok(Number.isFinite(Number(await page.textContent('#r-learned'))), 'the report shows the learned score');
  await page.screenshot({ path: join(shots, 'report-trainee.png'), fullPage: true });

  // The instructor page with the instructor token lists the session.
  await page.goto(base + '/instructor.html');
  await page.fill('#token', TOKEN);
  await page.click('#auth button');
  await page.waitForSelector('#sessions tbody tr');
  await page.click('#sessions tbody tr');
  await page.waitForFunction(() => document.querySelector('#r-trainee').textContent === 'browser-1');
  await page.screenshot({ path: join(shots, 'report-instructor.png'), fullPage: true });
  assert.deepEqual(errors, []);
});

test('server data is shown as text: markup in a session list never runs', async () => {
  const { page, errors } = await watchedPage();
  const evil = '<img src=x onerror="window.__xss=1">';
  await page.route('**/api/sessions?limit=200', route => route.fulfill({
    contentType: 'application/json',
    body: JSON.stringify([{ id: 'x1', trainee_id: evil, status: evil, score: 0, expert: false, seed: 1, started_ms: 0 }]),
  }));
  await page.goto(base + '/instructor.html');
  await page.fill('#token', TOKEN);
  await page.click('#auth button');
  await page.waitForSelector('#sessions tbody tr');
  assert.equal(await page.evaluate(() => window.__xss), undefined, 'no injected script ran');
  assert.equal(await page.evaluate(() => document.querySelectorAll('#sessions img').length), 0, 'no element was made');
  assert.ok((await page.textContent('#sessions tbody')).includes(evil), 'the text is shown as it is');
  assert.deepEqual(errors, []);
});

test("an imported session's report shows the file's own score beside ours and the events its counters imply", async () => {
  const { page, errors } = await watchedPage();
  // Stored beside the running server (WAL): the fixture of tests/data/vortex/README.md.
  execFileSync(bin, ['import', join(root, 'tests/data/vortex/rises.csv'), '--db', join(dir, 'x.db')]);
  await page.goto(`${base}/instructor.html#session=fx-rises&token=${TOKEN}`);
  await page.waitForSelector('#r-file:not(.hidden)');
  assert.equal(await page.textContent('#r-score'), '-21', 'ours');
  assert.equal(await page.textContent('#r-file .file-score'), '-31', "the file's own");
  assert.match(await page.textContent('#r-file'), /10 points below ours/);
  assert.match(await page.textContent('#r-file .not-judged'), /Average score per path/);
  assert.equal((await page.$$('#r-events tr')).length, 9, 'one event per counter rise');
  await page.screenshot({ path: join(shots, 'report-imported.png'), fullPage: true });
  assert.deepEqual(errors, []);
});

// The fixture (tests/it/pilot.rs makes it): untrained, biased to swing
// left and raise the boom, 30 actions (3 s) once the engine runs.
test('a trainee watches a policy drive a session: keys move nothing, and it ends on its own', async () => {
  const { page, errors } = await watchedPage();
  const credential = await enrolOnPage(page, 'browser-3', 'Browser Three');
  await page.goto(base + '/');
  await page.waitForSelector('#watch:not(.hidden)');
  assert.deepEqual(await page.$$eval('#policy option', os => os.map(o => o.value)), ['swing-left']);
  assert.ok(!(await page.isVisible('#pilot')), 'no label before a piloted session');
  await page.fill('#trainee', 'browser-3');
  await page.fill('#credential', credential);
  await page.fill('#seed', '5');
  await page.selectOption('#policy', 'swing-left');
  await page.click('#watch-start');
  await page.waitForFunction(() => document.querySelector('#status').textContent.includes('seed 5'));
  assert.equal(await page.textContent('#pilot'), 'driven by policy swing-left');
  assert.ok(await page.isVisible('#pilot'));
  assert.ok(await page.isDisabled('#dial-up'), 'the dial is the policy\'s');
  await page.waitForFunction(() => document.querySelector('#joints').textContent !== '–');
  const swing0 = Number((await page.textContent('#joints')).trim().split(/\s+/)[0]);
  // Hold D (swing right) and turn the dial down: the HUD sends neither.
  await page.keyboard.down('d');
  await page.keyboard.press('[');
  await page.waitForFunction(() => Number(document.querySelector('#time').textContent) > 2, null, { timeout: 15000 });
  await page.screenshot({ path: join(shots, 'hud-piloted.png') });
  await page.waitForSelector('#summary:not(.hidden)', { timeout: 30000 });
  await page.keyboard.up('d');
  assert.equal(await page.textContent('#sum-status'), 'ended', 'ended by the policy, as an end would');
  const swing1 = Number((await page.textContent('#joints')).trim().split(/\s+/)[0]);
  assert.ok(swing1 > swing0 + 0.02, `the policy swung left: ${swing0} → ${swing1}`);
  assert.ok(Number(await page.textContent('#time')) > 3, 'time went on while it drove');
  assert.ok(Math.abs(Number(await page.textContent('#rpm')) - 1800) < 50, 'at the policy\'s engine speed');

  // A policy the server does not offer is refused at once, with the reason.
  await page.click('#again');
  await page.waitForFunction(() => document.querySelector('#pilot').textContent === 'driven by policy swing-left');
  await page.click('#end');
  await page.waitForSelector('#summary:not(.hidden)');
  await page.evaluate(() => { const o = document.createElement('option'); o.value = o.textContent = 'gone'; document.querySelector('#policy').append(o); });
  await page.selectOption('#policy', 'gone');
  await page.click('#watch-start');
  await page.waitForFunction(() => document.querySelector('#conn-message').textContent.includes('no policy named `gone`'));
  assert.deepEqual(errors, []);
});

test('the HUD reconnects after the server drops and says what happened', async () => {
  const { page, errors } = await watchedPage();
  const credential = await enrolOnPage(page, 'browser-2', 'Browser Two');
  await startSession(page, 'browser-2', credential, 6);
  const first = await page.getAttribute('#status', 'data-session');
  // The server dies (SIGKILL) and comes back on the same address.
  const addr = base.slice('http://'.length);
  const dead = new Promise(r => server.once('exit', r));
  server.kill('SIGKILL');
  await dead;
  await page.waitForFunction(() => document.querySelector('#conn-message').textContent.includes('Reconnecting'), null, { timeout: 15000 });
  await page.screenshot({ path: join(shots, 'hud-reconnecting.png') });
  await startServer(addr);
  await page.waitForFunction(() => document.querySelector('#conn-message').textContent.includes('Reconnected'), null, { timeout: 60000 });
  const second = await page.getAttribute('#status', 'data-session');
  assert.notEqual(second, first, 'a new session');
  assert.deepEqual(errors, []);
});
