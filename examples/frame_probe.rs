use excaval::protocol::{ServerMsg, VERSION};
use excaval::{Setpoints, Sim, SimConfig};
fn main() {
    let mut sim = Sim::new(SimConfig::default(), 1).unwrap();
    sim.step(&Setpoints::default());
    let out = sim.output();
    let st = ServerMsg::State {
        v: VERSION,
        step: out.step,
        time: out.time,
        seq: 1,
        joints: out.joints,
        tip: out.tip,
        bodies: out.bodies.clone(),
    };
    let s = serde_json::to_string(&st).unwrap();
    println!("bodies {} state bytes {}", out.bodies.len(), s.len());
    let t = std::time::Instant::now();
    for _ in 0..10000 {
        std::hint::black_box(serde_json::to_string(&st).unwrap());
    }
    println!("serialize {:?}", t.elapsed() / 10000);
    let t = std::time::Instant::now();
    for _ in 0..10000 {
        let m: ServerMsg = serde_json::from_str(&s).unwrap();
        std::hint::black_box(m);
    }
    println!("parse {:?}", t.elapsed() / 10000);
    let sc = ServerMsg::Score {
        v: VERSION,
        step: 1,
        time: 0.1,
        rubric: excaval::protocol::RubricScore {
            total: 0.0,
            delta: 0.0,
        },
        learned: None,
        metrics: out.metrics.clone(),
    };
    println!("score bytes {}", serde_json::to_string(&sc).unwrap().len());
    println!(
        "metrics json bytes {}",
        serde_json::to_string(&out.metrics).unwrap().len()
    );
}
