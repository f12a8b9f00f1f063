//! Physics steps per second of the default Arc Swipe world on one thread,
//! against a bare rapier step of the same bodies.
//!
//! - `excaval_step`: `Sim::step` replaying a recorded `smooth` session
//!   (valves, pump, servo references, rapier, loads, engine, infractions,
//!   exercise, metrics, rubric, body poses for rendering);
//! - `bare_rapier_step`: the same rapier world, stepped with the same
//!   recorded motor targets and nothing else.
//!
//! Criterion times each; then both run interleaved, round by round, in the
//! same process, and the bench prints the real-time factor of each and
//! their ratio (the figure to quote: the machine is shared and noisy).
//! Run: `make bench` (or `cargo bench --bench sim_step`).

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{criterion_group, Criterion};
use excaval::operators::{ScriptedOperator, Style};
use excaval::sim::world::World;
use excaval::sim::ServoCommand;
use excaval::{Setpoints, Sim, SimConfig};

struct Recording {
    initial: Sim,
    setpoints: Vec<Setpoints>,
    servo: Vec<ServoCommand>,
}

fn record() -> Recording {
    let initial = Sim::new(SimConfig::default(), 1).expect("default sim");
    let mut sim = initial.clone();
    let mut op = ScriptedOperator::new(Style::Smooth, sim.course());
    let (mut setpoints, mut servo) = (Vec::new(), Vec::new());
    loop {
        let sp = op.act_in(&sim);
        let done = sim.step(&sp).done;
        setpoints.push(sp);
        servo.push(sim.servo_command());
        if done {
            break;
        }
    }
    Recording {
        initial,
        setpoints,
        servo,
    }
}

fn bare_world(r: &Recording) -> World {
    let c = r.initial.config();
    World::new(r.initial.course(), c)
}

/// Run `n` excaval steps, wrapping around the recording.
fn run_sim(r: &Recording, n: usize) -> Duration {
    let mut sim = r.initial.clone();
    let mut k = 0;
    let start = Instant::now();
    for _ in 0..n {
        if k == r.setpoints.len() {
            sim = r.initial.clone();
            k = 0;
        }
        black_box(sim.step(&r.setpoints[k]));
        k += 1;
    }
    start.elapsed()
}

/// Run `n` bare rapier steps with the recorded motor targets.
fn run_bare(r: &Recording, world0: &World, n: usize) -> Duration {
    let gains = r.initial.config().servo_gains;
    let mut world = world0.clone();
    let mut k = 0;
    let start = Instant::now();
    for _ in 0..n {
        if k == r.servo.len() {
            world = world0.clone();
            k = 0;
        }
        world.drive(&r.servo[k].target, &r.servo[k].speed, &gains);
        world.step();
        black_box(&world);
        k += 1;
    }
    start.elapsed()
}

fn benches(c: &mut Criterion) {
    let r = record();
    let w = bare_world(&r);
    c.bench_function("excaval_step", |b| {
        b.iter_custom(|n| run_sim(&r, n as usize))
    });
    c.bench_function("bare_rapier_step", |b| {
        b.iter_custom(|n| run_bare(&r, &w, n as usize))
    });
}

criterion_group!(group, benches);

fn side_by_side(rounds: usize) {
    let r = record();
    let w = bare_world(&r);
    let dt = r.initial.config().dt;
    let n = r.setpoints.len();
    let (mut ours, mut bare) = (Vec::new(), Vec::new());
    for _ in 0..rounds {
        ours.push(run_sim(&r, n).as_secs_f64());
        bare.push(run_bare(&r, &w, n).as_secs_f64());
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (o, b) = (median(&mut ours), median(&mut bare));
    let rtf = |t: f64| n as f64 * dt / t;
    println!();
    println!(
        "side by side, {n} steps per round (one smooth session), median of 15 interleaved rounds:"
    );
    println!(
        "  excaval Sim::step   {:>10.0} steps/s   {:>7.0}x real time",
        n as f64 / o,
        rtf(o)
    );
    println!(
        "  bare rapier step    {:>10.0} steps/s   {:>7.0}x real time",
        n as f64 / b,
        rtf(b)
    );
    println!(
        "  excaval / bare      {:>10.3}x the bare step's time",
        o / b
    );
}

fn main() {
    group();
    Criterion::default().configure_from_args().final_summary();
    // Under `cargo test` (no `--bench`) run one round as a smoke check only.
    let benching = std::env::args().any(|a| a == "--bench");
    side_by_side(if benching { 15 } else { 1 });
}
