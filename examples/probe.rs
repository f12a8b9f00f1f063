use excaval::{Setpoints, Sim, SimConfig};
fn main() {
    for phi_t in [0.0, 0.4, 0.6, 0.8, 1.2, 1.57] {
      for (name, sp) in [("boom down stick in", [0.0, -0.6, -0.6, 0.0]), ("boom down stick in curl", [0.0, -0.6, -0.6, -0.6])] {
        let mut sim = Sim::new(SimConfig::default(), 1).unwrap();
        // swing first
        for _ in 0..(6 * 60) {
            let e = phi_t - sim.output().joints[0].angle;
            sim.step(&Setpoints::new([(2.0*e).clamp(-0.5,0.5), 0.0, 0.0, 0.0]));
        }
        for _ in 0..(6 * 60) {
            let e = phi_t - sim.output().joints[0].angle;
            sim.step(&Setpoints::new([(2.0*e).clamp(-0.5,0.5), sp[1], sp[2], sp[3]]));
        }
        let m = &sim.output().metrics;
        println!("{phi_t} {name}: equip {} env {} tip {:?}", m.equipment_collisions, m.environment_collisions, sim.output().tip);
      }
    }
}
