// The 3D view: the machine, poles, balls and gates from the `welcome`
// description, moved by `state` frames. World is z-up, metres.
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

const COLORS = {
  undercarriage: 0x3b3f45, house: 0xf0b429, cab: 0x9fb7c9, counterweight: 0xc48f1c,
  boom: 0xf0b429, stick: 0xe3a61c, bucket: 0x707880,
};

export class View {
  constructor(container) {
    this.renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    this.renderer.setPixelRatio(window.devicePixelRatio || 1);
    container.appendChild(this.renderer.domElement);
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color(0x9cc3e0);
    this.camera = new THREE.PerspectiveCamera(50, 1, 0.1, 500);
    this.camera.up.set(0, 0, 1);
    this.camera.position.set(-9, -13, 10);
    this.controls = new OrbitControls(this.camera, this.renderer.domElement);
    this.controls.target.set(3, 0, 1.5);
    this.controls.update();
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x445533, 1.2));
    const sun = new THREE.DirectionalLight(0xffffff, 1.5);
    sun.position.set(10, -20, 30);
    this.scene.add(sun);
    const ground = new THREE.Mesh(new THREE.PlaneGeometry(120, 120), new THREE.MeshLambertMaterial({ color: 0x8a7a5c }));
    this.scene.add(ground);
    this.bodies = new Map();
    this.resize = () => {
      const w = container.clientWidth, h = container.clientHeight;
      this.renderer.setSize(w, h, false);
      this.camera.aspect = w / Math.max(h, 1);
      this.camera.updateProjectionMatrix();
    };
    window.addEventListener('resize', this.resize);
    this.resize();
    const loop = () => { this.renderer.render(this.scene, this.camera); requestAnimationFrame(loop); };
    loop();
  }

  key(body) { return body.index === undefined ? body.kind : `${body.kind}-${body.index}`; }

  group(name) {
    const g = new THREE.Group();
    this.scene.add(g);
    this.bodies.set(name, g);
    return g;
  }

  build(welcome) {
    for (const g of this.bodies.values()) this.scene.remove(g);
    this.bodies.clear();
    const groups = {};
    for (const name of ['undercarriage', 'house', 'boom', 'stick', 'bucket']) groups[name] = this.group(name);
    for (const s of welcome.machine.shapes) {
      const [hx, hy, hz] = s.half_extents;
      const mesh = new THREE.Mesh(new THREE.BoxGeometry(2 * hx, 2 * hy, 2 * hz),
        new THREE.MeshLambertMaterial({ color: COLORS[s.part] ?? 0x888888 }));
      mesh.position.set(...s.center);
      groups[s.body].add(mesh);
    }
    const p = welcome.course.params;
    welcome.course.gates.forEach((gate, gi) => {
      for (let side = 0; side < 2; side++) {
        const i = gi * 2 + side, h = gate.pole_height;
        const pole = this.group(`pole-${i}`);
        const post = new THREE.Mesh(new THREE.BoxGeometry(2 * p.pole_radius, 2 * p.pole_radius, h),
          new THREE.MeshLambertMaterial({ color: side ? 0xd9482b : 0xf5f5f5 }));
        pole.add(post);
        const base = new THREE.Mesh(new THREE.BoxGeometry(0.6, 0.6, 0.08), new THREE.MeshLambertMaterial({ color: 0x333333 }));
        base.position.z = 0.04 - h / 2;
        pole.add(base);
        pole.position.set(gate.poles[side][0], gate.poles[side][1], h / 2);
        const ball = this.group(`ball-${i}`);
        ball.add(new THREE.Mesh(new THREE.SphereGeometry(p.ball_radius, 16, 12), new THREE.MeshLambertMaterial({ color: 0xd7f542 })));
        ball.position.set(gate.poles[side][0], gate.poles[side][1], h + p.ball_radius);
      }
      // The gate's corridor, drawn as a faint frame between its poles.
      const [a, b] = gate.poles;
      const pts = [[a[0], a[1], gate.corridor_low], [b[0], b[1], gate.corridor_low], [b[0], b[1], gate.pole_height], [a[0], a[1], gate.pole_height], [a[0], a[1], gate.corridor_low]]
        .map(q => new THREE.Vector3(...q));
      const line = new THREE.Line(new THREE.BufferGeometry().setFromPoints(pts), new THREE.LineBasicMaterial({ color: 0x2266ff }));
      line.userData.gate = gi;
      // Which way through, as an arrow on the ground across the gate's
      // line: along the arc for a swing gate, out or in for a reach gate
      // (a child of the frame, so it is coloured and removed with it).
      const [c, s] = [Math.cos(gate.angle), Math.sin(gate.angle)];
      const along = welcome.course.arc_direction[gate.arc] ?? 1;
      const u = gate.kind === 'reach_out' ? [c, s] : gate.kind === 'reach_in' ? [-c, -s] : [-s * along, c * along];
      const mid = [gate.radius * c, gate.radius * s];
      const at = (k, w) => new THREE.Vector3(mid[0] + k * u[0] - w * u[1], mid[1] + k * u[1] + w * u[0], 0.03);
      const arrow = new THREE.LineSegments(new THREE.BufferGeometry().setFromPoints(
        [at(-0.8, 0), at(0.8, 0), at(0.8, 0), at(0.5, 0.2), at(0.8, 0), at(0.5, -0.2)]), line.material);
      arrow.name = `gate-${gi}-direction`;
      line.add(arrow);
      this.scene.add(line);
      this.bodies.set(`gate-${gi}`, line);
    });
    // A course with a final path: the zone where the bucket is set down, on
    // the ground, as the rule reads it (half_size either side of its radius,
    // and along its arc an angle of half_size / radius either side).
    const f = welcome.course.finish;
    if (f) {
      const w = f.half_size / f.radius, n = 16;
      const at = (r, a) => new THREE.Vector3(r * Math.cos(a), r * Math.sin(a), 0.02);
      const pts = [];
      for (let k = 0; k <= n; k++) pts.push(at(f.radius - f.half_size, f.angle - w + 2 * w * k / n));
      for (let k = n; k >= 0; k--) pts.push(at(f.radius + f.half_size, f.angle - w + 2 * w * k / n));
      pts.push(pts[0].clone());
      const zone = new THREE.Line(new THREE.BufferGeometry().setFromPoints(pts), new THREE.LineBasicMaterial({ color: 0x22aa44 }));
      this.scene.add(zone);
      this.bodies.set('finish', zone);
    }
  }

  markGate(index, color) {
    const g = this.bodies.get(`gate-${index}`);
    if (g) g.material.color.set(color);
  }

  update(state) {
    for (const b of state.bodies) {
      const g = this.bodies.get(this.key(b.body));
      if (!g) continue;
      g.position.set(...b.position);
      g.quaternion.set(...b.rotation);
    }
  }
}
