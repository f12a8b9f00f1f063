//! The learned scorer's cost, side by side with PyTorch eager on the same
//! windows.
//!
//! - streaming: `ScoreStream::push` for every 10 Hz sample of a recorded
//!   session (most pushes only buffer; one in ten runs both encoders, and
//!   one in ten × (window + 1) the decoder on the waiting points, when the
//!   models score by prediction error): p50, p99 and max per push, and
//!   per model point (mean and median);
//! - batch: `Scorer::score_session` on the same session (encoders in one
//!   batched run, the decoder in runs of window + 1 points): time per point;
//! - PyTorch eager (`models/pipeline/excaval_pipeline/bench.py`, one
//!   thread, the same windows): per point one at a time and batched — run
//!   between our rounds.
//!
//! Prints each round and the medians; the ratios are the figures to quote.
//! Run: `make bench-scorer`.

mod common;

use std::path::Path;
use std::time::Instant;

use common::median;

use excaval::operators::Style;
use excaval::score::{FeatureStream, Scorer};

const ROUNDS: usize = 5;

fn quantile(v: &[f64], q: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s[((s.len() - 1) as f64 * q).round() as usize]
}

fn main() {
    // `cargo test --all-targets` runs this binary too, without `--bench`:
    // then one quick round checks it works, and times nothing.
    let benching = std::env::args().any(|a| a == "--bench");
    let rounds = if benching { ROUNDS } else { 1 };
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let models = root.join("models");
    let scorer = match Scorer::load(&models) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("cannot load the models: {e}");
            std::process::exit(1);
        }
    };
    // A novice session (minutes long, infractions in bursts) sampled at
    // 10 Hz, the rate of a live session's score frames: most pushes only
    // hold a sample, one in ten completes a model point.
    let (_, rec) = excaval::operators::headless::run_sampled(
        excaval::SimConfig::default(),
        "novice",
        &Style::Novice.profile(),
        1,
        1,
        0.1,
    )
    .unwrap_or_else(|e| panic!("session: {e}"));
    let samples: Vec<(f64, excaval::sim::Metrics)> = rec
        .samples
        .into_iter()
        .map(|s| (s.time, s.metrics))
        .collect();

    // The windows, for PyTorch.
    let mut features = FeatureStream::new(scorer.manifest()).unwrap_or_else(|e| panic!("{e}"));
    let mut points = Vec::new();
    for (t, m) in &samples {
        points.extend(features.push(*t, m).unwrap_or_else(|e| panic!("{e}")));
    }
    let windows_file = root.join("target").join("scorer-bench-windows.json");
    let windows: Vec<f32> = points.iter().flat_map(|p| p.window.clone()).collect();
    let counts: Vec<f32> = points.iter().flat_map(|p| p.counts.clone()).collect();
    std::fs::write(
        &windows_file,
        serde_json::json!({ "windows": windows, "counts": counts }).to_string(),
    )
    .unwrap_or_else(|e| panic!("writing {}: {e}", windows_file.display()));
    let python = common::venv_python(&models);
    println!(
        "{} samples (10 Hz), {} model points (1 Hz); {rounds} rounds",
        samples.len(),
        points.len()
    );

    let (mut p50s, mut p99s, mut point_p50s, mut batch_pp, mut torch_one, mut torch_batch) =
        (vec![], vec![], vec![], vec![], vec![], vec![]);
    let (mut point_means, mut maxima) = (vec![], vec![]);
    for round in 0..rounds {
        let mut stream = scorer.stream().unwrap_or_else(|e| panic!("{e}"));
        let mut per_push = Vec::with_capacity(samples.len());
        let mut per_point = Vec::new();
        for (t, m) in &samples {
            let t0 = Instant::now();
            let out = stream.push(*t, m).unwrap_or_else(|e| panic!("{e}"));
            let dt = t0.elapsed().as_secs_f64();
            per_push.push(dt);
            if out.is_some() {
                per_point.push(dt);
            }
        }
        let t0 = Instant::now();
        let scored = scorer
            .score_session(&samples)
            .unwrap_or_else(|e| panic!("{e}"));
        let batch = t0.elapsed().as_secs_f64() / scored.points as f64;
        let (p50, p99) = (quantile(&per_push, 0.5), quantile(&per_push, 0.99));
        let pp = quantile(&per_point, 0.5);
        // The mean carries the decoder's batched runs (one per window + 1
        // points, when the models score by prediction error); the median
        // does not.
        let mean = per_point.iter().sum::<f64>() / per_point.len().max(1) as f64;
        let max = per_push.iter().copied().fold(0.0, f64::max);
        print!(
            "round {round}: push p50 {:.1} µs p99 {:.1} µs max {:.1} µs; per point {:.1} µs streaming (median; mean {:.1} µs), {:.1} µs batched",
            p50 * 1e6,
            p99 * 1e6,
            max * 1e6,
            pp * 1e6,
            mean * 1e6,
            batch * 1e6
        );
        point_means.push(mean);
        maxima.push(max);
        p50s.push(p50);
        p99s.push(p99);
        point_p50s.push(pp);
        batch_pp.push(batch);
        if benching && python.is_file() {
            match common::run_pytorch(
                &python,
                &models,
                "excaval_pipeline.bench",
                [windows_file.as_os_str(), models.as_os_str()],
            ) {
                Some(v) => {
                    let one = v["per_point_single"].as_f64().unwrap_or(f64::NAN);
                    let b = v["per_point_batched"].as_f64().unwrap_or(f64::NAN);
                    println!(
                        "; PyTorch eager {:.1} µs one by one, {:.1} µs batched",
                        one * 1e6,
                        b * 1e6
                    );
                    torch_one.push(one);
                    torch_batch.push(b);
                }
                None => println!("; PyTorch run failed"),
            }
        } else {
            println!("{}", common::PYTORCH_SKIPPED);
        }
    }
    let (pp, b) = (median(point_means), median(batch_pp));
    println!(
        "median: push p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs; per point {:.1} µs streaming (mean; median {:.1} µs), {:.2} µs batched",
        median(p50s) * 1e6,
        median(p99s) * 1e6,
        median(maxima) * 1e6,
        pp * 1e6,
        median(point_p50s) * 1e6,
        b * 1e6
    );
    if !torch_one.is_empty() {
        let (t1, tb) = (median(torch_one), median(torch_batch));
        println!(
            "PyTorch eager per point: {:.1} µs one by one, {:.2} µs batched; ratios: streaming {:.1}× faster, batch {:.1}× faster than eager one by one ({:.1}× than eager batched)",
            t1 * 1e6,
            tb * 1e6,
            t1 / pp,
            t1 / b,
            tb / b
        );
    }
}
