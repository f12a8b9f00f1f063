use excaval::operators::{ScriptedOperator, Style};
use excaval::{Setpoints, Sim, SimConfig};
use std::time::Instant;
fn run(n: usize, sps: &[Setpoints]) -> f64 {
    let mut sims: Vec<Sim> = (0..n)
        .map(|_| Sim::new(SimConfig::default(), 1).unwrap())
        .collect();
    let steps = 1200usize;
    let t = Instant::now();
    for k in 0..steps {
        for s in sims.iter_mut() {
            std::hint::black_box(s.step(&sps[k % sps.len()]));
        }
    }
    1e6 * t.elapsed().as_secs_f64() / (steps * n) as f64
}
fn main() {
    let initial = Sim::new(SimConfig::default(), 1).unwrap();
    let mut sim = initial.clone();
    let mut op = ScriptedOperator::new(Style::Smooth, sim.course());
    let mut sps: Vec<Setpoints> = Vec::new();
    loop {
        let sp = op.act_in(&sim);
        let d = sim.step(&sp).done;
        sps.push(sp);
        if d {
            break;
        }
    }
    println!("one thread, 150: {:.1} us/step", run(150, &sps));
    let a = std::thread::scope(|sc| {
        let h: Vec<_> = (0..2).map(|_| sc.spawn(|| run(150, &sps))).collect();
        h.into_iter().map(|h| h.join().unwrap()).collect::<Vec<_>>()
    });
    println!("two threads, 150 each: {:?} us/step", a);
}
