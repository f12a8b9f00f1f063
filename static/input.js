// Operator input: keyboard or gamepad, ISO control pattern, values in [-1, 1].
//
// ISO pattern (the common excavator pattern):
//   left stick  ← / →  swing left / right     ↑ / ↓  stick out / in
//   right stick ← / →  bucket curl / dump     ↑ / ↓  boom down / up
// Keyboard (the same pattern):
//   A / D  swing left / right    W / S  stick out / in
//   J / L  bucket curl / dump    I / K  boom down / up
//   hold Shift for half speed
// The engine-speed dial: [ / ] (or - / +) one detent down / up; on a
// gamepad the shoulder buttons LB / RB (or the d-pad down / up).
const DIAL_KEYS = { '[': -1, '-': -1, ']': 1, '+': 1, '=': 1 };
const DIAL_BUTTONS = [[4, -1], [5, 1], [13, -1], [12, 1]];
const KEYS = { a: [0, 1], d: [0, -1], i: [1, -1], k: [1, 1], w: [2, 1], s: [2, -1], j: [3, -1], l: [3, 1] };

export class Input {
  constructor(target = window) {
    this.down = new Set();
    this.slow = false;
    this.dial = 0;
    this.buttons = new Set();
    target.addEventListener('keydown', e => {
      if (e.target.tagName === 'INPUT') return;
      if (DIAL_KEYS[e.key] && !e.repeat) this.dial += DIAL_KEYS[e.key];
      this.down.add(e.key.toLowerCase());
      this.slow = e.shiftKey;
    });
    target.addEventListener('keyup', e => { this.down.delete(e.key.toLowerCase()); this.slow = e.shiftKey; });
    window.addEventListener('blur', () => this.down.clear());
  }

  /** Dial detents asked for since the last call (+ up, − down). */
  dialSteps() {
    const pads = navigator.getGamepads ? [...navigator.getGamepads()].filter(Boolean) : [];
    for (const [b, step] of DIAL_BUTTONS) {
      const pressed = Boolean(pads[0]?.buttons[b]?.pressed);
      // A press counts once, on its way down.
      if (pressed && !this.buttons.has(b)) this.dial += step;
      if (pressed) this.buttons.add(b); else this.buttons.delete(b);
    }
    const steps = this.dial;
    this.dial = 0;
    return steps;
  }

  /** [swing, boom, stick, bucket] */
  read() {
    const u = [0, 0, 0, 0];
    for (const k of this.down) {
      const m = KEYS[k];
      if (m) u[m[0]] += m[1];
    }
    const pads = navigator.getGamepads ? [...navigator.getGamepads()].filter(Boolean) : [];
    if (pads.length) {
      const ax = pads[0].axes, dz = v => (Math.abs(v) < 0.08 ? 0 : v);
      // Gamepad y axes are + down: stick out is left stick up, boom up is right stick down.
      u[0] += -dz(ax[0] ?? 0);
      u[2] += -dz(ax[1] ?? 0);
      u[3] += dz(ax[2] ?? 0);
      u[1] += dz(ax[3] ?? 0);
    }
    const scale = this.slow ? 0.5 : 1;
    return u.map(v => Math.max(-1, Math.min(1, v * scale)));
  }
}
