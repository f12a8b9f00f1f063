// The HUD in a real browser: Debian's chromium, headless, driven by
// playwright-core against a server this test starts. Screenshots go to
// artifacts/ (ignored).
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { spawn } from 'node:child_process';
import { mkdtempSync, mkdirSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { createInterface } from 'node:readline';
import { chromium } from 'playwright-core';

const root = new URL('../..', import.meta.url).pathname;
const bin = process.env.EXCAVAL_BIN ?? join(root, 'target/debug/excaval');
const shots = join(root, 'artifacts');
const TOKEN = 'browser-test-token';
let server, base, browser;

before(async () => {
  mkdirSync(shots, { recursive: true });
  const dir = mkdtempSync(join(tmpdir(), 'excaval-hud-'));
  server = spawn(bin, ['serve', '--addr', '127.0.0.1:0', '--db', join(dir, 'x.db'), '--instructor-token', TOKEN,
    '--static', join(root, 'static'), '--vendor', join(root, 'node_modules')], { stdio: ['ignore', 'ignore', 'pipe'] });
  base = await new Promise((resolve, reject) => {
    const lines = createInterface({ input: server.stderr });
    lines.on('line', l => { const m = l.match(/addr=(\S+)/); if (m) resolve(`http://${m[1]}`); });
    server.on('exit', c => reject(new Error(`server exited ${c}`)));
  });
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

test('a trainee drives with the keyboard, hits a pole, ends, and reads the report', async () => {
  const page = await browser.newPage({ viewport: { width: 1280, height: 800 } });
  const errors = [];
  page.on('pageerror', e => errors.push(String(e)));
  await page.goto(base + '/');
  await page.fill('#trainee', 'browser-1');
  await page.fill('#seed', '4');
  await page.click('#start');
  await page.waitForFunction(() => document.querySelector('#status').textContent.includes('seed 4'));
  await page.waitForFunction(() => document.querySelector('#joints').textContent !== '–');
  const before = await page.textContent('#joints');
  const swing0 = Number(before.trim().split(/\s+/)[0]);

  // Hold D: swing right. With seed 4 the bucket meets the first pole within a second.
  await page.keyboard.down('d');
  await page.waitForFunction(() => Number(document.querySelector('#poles-touched').textContent) >= 1, null, { timeout: 15000 });
  await page.keyboard.up('d');
  const after = await page.textContent('#joints');
  const swing1 = Number(after.trim().split(/\s+/)[0]);
  assert.ok(swing1 < swing0 - 0.05, `the machine swung right: ${swing0} → ${swing1}`);
  // The learned scores arrive once a second; the touch costs safety
  // points and the HUD says why.
  await page.waitForFunction(() => document.querySelector('#advice').textContent.includes('poles touched'), null, { timeout: 10000 });
  assert.ok(Number(await page.textContent('#learned-safety')) < 100, 'the touch cost learned safety points');
  assert.ok(Number.isFinite(Number(await page.textContent('#learned-dynamic'))));
  await page.screenshot({ path: join(shots, 'hud-driving.png') });

  await page.click('#end');
  await page.waitForSelector('#summary:not(.hidden)');
  assert.equal(await page.textContent('#sum-status'), 'ended');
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
