//! The synthetic operator population: determinism, the expert share, every
//! infraction type, and the rubric ranking following skill.

use excaval::operators::population::{run, spearman, PopulationConfig, SyntheticSession};
use excaval::sim::Metrics;

fn bits(s: &SyntheticSession) -> Vec<u64> {
    s.recording
        .samples
        .iter()
        .flat_map(|x| std::iter::once(x.time).chain(x.metrics.values()))
        .map(f64::to_bits)
        .collect()
}

#[test]
fn a_population_is_bit_identical_whatever_the_threads() {
    let config = PopulationConfig {
        operators: 6,
        sessions: 1,
        seed: 3,
        ..Default::default()
    };
    let one = run(
        &PopulationConfig {
            threads: 1,
            ..config.clone()
        },
        &|_, _| {},
    )
    .expect("runs");
    let two = run(
        &PopulationConfig {
            threads: 2,
            ..config
        },
        &|_, _| {},
    )
    .expect("runs");
    assert_eq!(one.len(), 6);
    for (a, b) in one.iter().zip(&two) {
        assert_eq!(a.operator, b.operator);
        assert_eq!(a.profile, b.profile);
        assert_eq!(a.recording.events, b.recording.events);
        assert_eq!(bits(a), bits(b), "{}", a.operator);
    }
    // Another seed is another population.
    let other = run(
        &PopulationConfig {
            operators: 6,
            seed: 4,
            ..Default::default()
        },
        &|_, _| {},
    )
    .expect("runs");
    assert_ne!(one[0].profile, other[0].profile);
}

#[test]
fn the_default_population_spans_the_scale_and_follows_skill() {
    let pop = run(&PopulationConfig::default(), &|_, _| {}).expect("runs");
    assert_eq!(pop.len(), 40 * 3);
    let experts = pop.iter().filter(|s| s.summary.expert).count();
    let share = experts as f64 / pop.len() as f64;
    assert!(
        // Issue #13 §3: 15–25 % expert sessions (seed 7 measures 22 %,
        // seeds 1–4 21–24 %; README).
        (0.15..=0.25).contains(&share),
        "{experts} expert sessions of 120"
    );
    let worst = pop.iter().map(|s| s.summary.score).fold(0.0, f64::min);
    assert!(worst <= -80.0, "worst {worst}");
    for name in excaval::sim::metrics::INFRACTION_COUNTERS {
        let with = pop
            .iter()
            .filter(|s| s.summary.summary.get(name).unwrap_or(0.0) > 0.0)
            .count();
        assert!(with > 0, "no operator has {name}");
    }
    let skill: Vec<f64> = pop.iter().map(|s| s.skill).collect();
    let score: Vec<f64> = pop.iter().map(|s| s.summary.rubric_rank()).collect();
    let rho = spearman(&skill, &score).expect("defined");
    // Issue #13 §3: ρ ≥ 0.8 (seed 7 measures 0.868; seeds 1–4 0.845–0.874).
    assert!(rho >= 0.8, "Spearman {rho}");
    // Every session is recorded at the scoring rate up to its end.
    for s in &pop {
        let last = s.recording.samples.last().expect("samples");
        assert_eq!(last.step, s.summary.steps);
        assert_eq!(&last.metrics, &s.summary.summary);
        let _: &Metrics = &last.metrics;
    }
}
