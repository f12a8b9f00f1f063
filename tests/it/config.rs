//! Simulator configurations from JSON: partial sections, unknown fields,
//! every field's domain through every entry point, the CLI's message, and
//! arbitrary configurations that must give `Ok` or a clear error, never a
//! panic or a hang.

use excaval::sim::config::MAX_STEPS;
use excaval::sim::{ConfigError, SimError};
use excaval::{Setpoints, Sim, SimConfig};
use proptest::prelude::*;
use serde_json::{json, Value};

use crate::common::{excaval, succeeded};

/// Parse `v` as a configuration and build a simulator from it: the field
/// the first error names (`Ok` when it builds).
fn build(v: &Value) -> Result<Sim, String> {
    let config: SimConfig = serde_json::from_value(v.clone()).map_err(|e| e.to_string())?;
    Sim::new(config, 1).map_err(|e| match e {
        SimError::Invalid(ConfigError::Invalid { field, .. }) => field,
        other => panic!("expected a field's error, got {other}"),
    })
}

fn refused_field(v: Value) -> String {
    match build(&v) {
        Ok(_) => panic!("{v} was accepted"),
        Err(field) => field,
    }
}

/// `path` (dot-separated, `[i]` for array elements) set to `value` in a
/// JSON object that holds nothing else.
fn with(path: &str, value: Value) -> Value {
    let mut root = json!({});
    let mut node = &mut root;
    let parts: Vec<&str> = path.split('.').collect();
    for (k, part) in parts.iter().enumerate() {
        let (name, index) = match part.split_once('[') {
            Some((n, i)) => (n, i.trim_end_matches(']').parse::<usize>().ok()),
            None => (*part, None),
        };
        let last = k + 1 == parts.len();
        let obj = node.as_object_mut().expect("an object on the path");
        match index {
            None if last => {
                obj.insert(name.into(), value);
                return root;
            }
            None => node = obj.entry(name).or_insert_with(|| json!({})),
            Some(i) => {
                // Start the array from the defaults so only element `i` changes.
                let defaults = serde_json::to_value(SimConfig::default()).expect("serialises");
                let mut d = &defaults;
                for p in &parts[..k] {
                    d = &d[*p];
                }
                let mut arr = d[name].clone();
                arr[i] = value;
                obj.insert(name.into(), arr);
                return root;
            }
        }
    }
    root
}

#[test]
fn the_issue_cases_are_errors_naming_their_field() {
    let cases = [
        (json!({"servo_lead": -0.1}), "servo_lead"),
        (
            with("hydraulics.max_torque[1]", json!(-330000.0)),
            "hydraulics.max_torque[1]",
        ),
        (with("course.jitter[0]", json!(-0.05)), "course.jitter[0]"),
        (with("course.jitter[1]", json!(1e300)), "course.jitter[1]"),
        (with("initial_joints[1]", json!(1.5)), "initial_joints[1]"),
        (with("initial_joints[2]", json!(0.0)), "initial_joints[2]"),
        (json!({"dt": 1e-300}), "dt"),
        (with("course.pole_mass", json!(-4.0)), "course.pole_mass"),
        (with("course.ball_mass", json!(-0.058)), "course.ball_mass"),
        (
            with("course.pole_radius", json!(-0.025)),
            "course.pole_radius",
        ),
        (
            with("course.ball_radius", json!(-0.034)),
            "course.ball_radius",
        ),
        (
            json!({"servo_gains": [[2500, 100], [-2500, 100], [2500, 100], [2500, 100]]}),
            "servo_gains[1][0]",
        ),
        (with("engine.inertia", json!(-6.0)), "engine.inertia"),
    ];
    for (v, field) in cases {
        assert_eq!(refused_field(v.clone()), field, "{v}");
    }
}

#[test]
fn unknown_fields_are_refused_in_every_section() {
    for v in [
        json!({"dt_s": 0.01}),
        json!({"course": {"gate_count": 4}}),
        json!({"hydraulics": {"max_flow_lpm": 440}}),
        json!({"engine": {"rated_kw": 110}}),
    ] {
        let e = refused_field(v.clone());
        assert!(e.contains("unknown field"), "{v}: {e}");
    }
}

#[test]
fn partial_hydraulics_and_engine_sections_keep_the_other_defaults() {
    let v = json!({
        "hydraulics": {"max_flow": 6.0e-3},
        "engine": {"power_reference": 100000.0},
        "course": {"gates": 4, "arcs": 2, "arc_sizes": [], "return_to_start": false}
    });
    let config: SimConfig = serde_json::from_value(v).expect("a partial config parses");
    let mut expected = SimConfig::default();
    expected.hydraulics.max_flow = 6.0e-3;
    expected.engine.power_reference = 100_000.0;
    expected.course.gates = 4;
    expected.course.arcs = 2;
    expected.course.arc_sizes.clear();
    expected.course.return_to_start = false;
    assert_eq!(config, expected);
    assert!(Sim::new(config, 1).is_ok());
}

#[test]
fn an_empty_config_is_the_default_bit_for_bit() {
    let config: SimConfig = serde_json::from_str("{}").expect("parses");
    assert_eq!(config, SimConfig::default());
    assert_eq!(config.dt.to_bits(), (1.0f64 / 60.0).to_bits());
}

#[test]
fn the_population_refuses_an_invalid_config_before_simulating() {
    let config = excaval::operators::population::PopulationConfig {
        operators: 2,
        sessions: 1,
        seed: 7,
        sim: SimConfig {
            servo_lead: -0.1,
            ..SimConfig::default()
        },
        threads: 1,
        ..Default::default()
    };
    let e = excaval::operators::population::run(&config, &|_, _| {}).expect_err("refused");
    assert!(e.to_string().contains("servo_lead"), "{e}");
    // A misjudgement scale that is no number, negative, or past the
    // profiles' range is refused before a session runs.
    for scale in [f64::NAN, -1.0, 10.0] {
        let bad = excaval::operators::population::PopulationConfig {
            misjudgement: scale,
            sim: SimConfig::default(),
            ..config.clone()
        };
        let e = excaval::operators::population::run(&bad, &|_, _| {}).expect_err("refused");
        assert!(e.to_string().contains("misjudgement"), "{scale}: {e}");
    }
}

/// An evenly split two-arc course, field by field as JSON.
const TWO_ARC_COURSE: &[(&str, &str)] = &[
    ("gates", "11"),
    ("arcs", "2"),
    ("arc_sizes", "[]"),
    ("sweep", "3.0"),
    ("sector_gap", "0.6"),
    ("arc_spacing", "1.5"),
    ("heading", "0.0"),
    // No finish: a final path's zone has rules of its own, and the
    // default's may have one.
    ("return_to_start", "false"),
];

/// Each field at both ends of its domain (the other fields at their
/// defaults, so cross-field rules hold): the simulator builds, and full
/// joystick for a second neither panics nor leaves the numbers.
#[test]
fn every_field_at_either_end_of_its_domain_builds_and_steps() {
    let pi2 = std::f64::consts::TAU;
    let ends: &[(&str, f64, f64)] = &[
        ("dt", 1e-3, 0.05),
        ("max_exercise_time", 1e-6, 16_000.0),
        ("initial_joints[0]", -pi2, pi2),
        ("initial_joints[1]", -0.698, 1.047),
        ("initial_joints[2]", -2.705, -0.698),
        ("initial_joints[3]", -1.920, 1.134),
        ("servo_lead", 1e-3, 0.5),
        ("solver_iterations", 1.0, 16.0),
        ("fail_at_pole_touches", 0.0, 1000.0),
        ("course.gates", 2.0, 64.0),
        ("course.arcs", 1.0, 2.0),
        ("course.inner_radius", 4.0, 7.5),
        ("course.arc_spacing", -2.5, 2.5),
        ("course.sweep", 0.81, 4.0),
        ("course.sector_gap", 0.0, 2.79),
        ("course.gap", 1.8, 5.0),
        ("course.pole_height[0]", 1.1, 2.2),
        ("course.pole_height[1]", 1.6, 5.0),
        ("course.corridor_low", 0.0, 0.8),
        ("course.jitter[0]", 0.0, 0.5),
        ("course.jitter[1]", 0.0, 1.0),
        ("course.pole_radius", 0.005, 0.2),
        ("course.pole_mass", 0.1, 1000.0),
        ("course.ball_radius", 0.005, 0.5),
        ("course.ball_mass", 0.001, 100.0),
        ("course.heading", -pi2, pi2),
        ("hydraulics.spool_tau", 1e-3, 10.0),
        ("hydraulics.dead_band", 0.0, 0.5),
        ("hydraulics.max_speed[0]", 0.01, 10.0),
        ("hydraulics.max_speed[1]", 0.01, 10.0),
        ("hydraulics.max_torque[0]", 10.0, 1e7),
        ("hydraulics.max_torque[1]", 10.0, 1e7),
        ("hydraulics.max_torque[3]", 10.0, 1e7),
        ("hydraulics.relief_pressure", 3e6, 1e9),
        ("hydraulics.ls_margin", 0.0, 1e8),
        ("hydraulics.standby_pressure", 1e4, 34.3e6),
        ("hydraulics.standby_flow", 0.0, 0.1),
        ("hydraulics.max_flow", 1e-6, 1.0),
        ("hydraulics.max_pump_power", 100.0, 1e7),
        ("hydraulics.pump_efficiency", 0.01, 1.0),
        ("engine.speed_settings[0]", 300.0, 1300.0),
        ("engine.peak_torque", 212.0, 1e5),
        ("engine.power_reference", 1e3, 1e7),
        ("engine.max_rpm", 1800.0, 1e4),
        ("engine.no_load_torque", 0.0, 805.0),
        ("engine.inertia", 0.01, 1e3),
        ("engine.governor_tau", 1e-3, 100.0),
        ("engine.start_delay", 0.0, 3600.0),
        ("engine.idle_fuel_linear", 0.0, 1.0),
        ("engine.idle_fuel_quadratic", 0.0, 1.0),
        ("engine.fuel_per_power", 0.0, 1e-3),
    ];
    let counts = [
        "solver_iterations",
        "fail_at_pole_touches",
        "course.gates",
        "course.arcs",
    ];
    let mut gains_ends = Vec::new();
    for (k, c) in [(1.0, 0.0), (1e6, 1e5), (1.0, 1e5), (1e6, 0.0)] {
        gains_ends.push(json!({"servo_gains": [[k, c], [k, c], [k, c], [k, c]]}));
    }
    let mut configs = gains_ends;
    // The smallest step, with a session short enough for the step bound.
    configs.push(json!({"dt": 1e-4, "max_exercise_time": 100.0}));
    for (path, lo, hi) in ends {
        for v in [lo, hi] {
            let value = if counts.contains(path) {
                json!(*v as u64)
            } else {
                json!(v)
            };
            let mut config = with(path, value);
            if path.starts_with("course.") {
                // The course's ends are those of an evenly split two-arc
                // layout (the default's six arcs bind the cross-field
                // rules tighter); the field under test wins.
                let course = config["course"].as_object_mut().expect("a course section");
                for (k, v) in TWO_ARC_COURSE {
                    course
                        .entry(*k)
                        .or_insert_with(|| serde_json::from_str(v).expect("json"));
                }
            }
            configs.push(config);
        }
    }
    for v in configs {
        let mut sim = build(&v).unwrap_or_else(|e| panic!("{v} refused: {e}"));
        let n = (1.0 / sim.config().dt).ceil().min(200.0) as usize;
        for k in 0..n {
            let a = if k % 40 < 20 { 1.0 } else { -1.0 };
            let out = sim.step(&Setpoints::new([a, a, -a, a]));
            assert!(
                out.metrics.values().iter().all(|m| !m.is_nan()),
                "{v}: NaN metric"
            );
        }
    }
}

#[test]
fn a_bad_config_file_exits_with_one_line_naming_the_field() {
    let dir = tempfile::tempdir().expect("tmp");
    let cases = [
        (r#"{"servo_lead": -0.1}"#, "servo_lead"),
        (r#"{"dt": 1e-300}"#, "dt"),
        (
            r#"{"hydraulics": {"max_torque": [75000, -1, 120000, 45000]}}"#,
            "hydraulics.max_torque[1]",
        ),
        (
            r#"{"course": {"jitter": [-0.05, 0.2]}}"#,
            "course.jitter[0]",
        ),
        (r#"{"engine": {"rated_kw": 110}}"#, "rated_kw"),
    ];
    for (text, field) in cases {
        let p = dir.path().join("bad.json");
        std::fs::write(&p, text).expect("write");
        let out = excaval(&["simulate", "--config", p.to_str().expect("utf-8 path")]);
        // 1 is an error returned from main; a panic exits 101.
        assert_eq!(out.status.code(), Some(1), "{text}");
        let err = String::from_utf8_lossy(&out.stderr);
        let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
        assert_eq!(lines.len(), 1, "{text}: {err}");
        assert!(
            lines[0].contains(field) && lines[0].contains("bad.json"),
            "{text}: {err}"
        );
    }
}

#[test]
fn a_partial_config_file_runs() {
    let dir = tempfile::tempdir().expect("tmp");
    let p = dir.path().join("short.json");
    let text = r#"{"max_exercise_time": 1.0, "hydraulics": {"max_flow": 0.006}, "engine": {"power_reference": 100000}}"#;
    std::fs::write(&p, text).expect("write");
    let out = excaval(&[
        "simulate",
        "--json",
        "--config",
        p.to_str().expect("utf-8 path"),
    ]);
    succeeded(&out);
    let v: Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(v["steps"], 60);
    assert_eq!(v["status"], "time_up");
}

#[test]
fn the_config_help_says_sections_may_be_partial_and_unknown_fields_are_errors() {
    let out = excaval(&["simulate", "--help"]);
    succeeded(&out);
    let help = String::from_utf8_lossy(&out.stdout);
    assert!(help.contains("any field of any section"), "{help}");
    assert!(help.contains("unknown field"), "{help}");
}

/// A step into a JSON tree: an object's key or an array's index.
#[derive(Debug, Clone, PartialEq)]
enum Step {
    Key(String),
    Index(usize),
}

/// Every node of `v` below the root: sections, fields, array elements.
fn paths(v: &Value, prefix: &mut Vec<Step>, out: &mut Vec<Vec<Step>>) {
    let children: Vec<(Step, &Value)> = match v {
        Value::Object(m) => m.iter().map(|(k, c)| (Step::Key(k.clone()), c)).collect(),
        Value::Array(a) => a
            .iter()
            .enumerate()
            .map(|(i, c)| (Step::Index(i), c))
            .collect(),
        _ => return,
    };
    for (step, child) in children {
        prefix.push(step);
        out.push(prefix.clone());
        paths(child, prefix, out);
        prefix.pop();
    }
}

/// The node at `path` in `root`, created on the way when missing: an object
/// as `{}` (so its section stays partial), an array from the defaults (so
/// only one element changes). `None` when junk in the way has no such child.
fn node_at<'a>(root: &'a mut Value, default: &Value, path: &[Step]) -> Option<&'a mut Value> {
    let mut node = root;
    let mut d = default;
    for step in path {
        d = match step {
            Step::Key(k) => &d[k.as_str()],
            Step::Index(i) => &d[*i],
        };
        let fresh = if d.is_array() { d.clone() } else { json!({}) };
        node = match step {
            Step::Key(k) => node.as_object_mut()?.entry(k.clone()).or_insert(fresh),
            Step::Index(i) => node.as_array_mut()?.get_mut(*i)?,
        };
    }
    Some(node)
}

/// One edit of a configuration.
#[derive(Debug, Clone)]
enum Edit {
    /// The default value times a factor (integers rounded).
    Scale(f64),
    /// Any finite number: huge, tiny, negative, zero.
    Number(f64),
    /// Null, a bool, a string, an integer, a nested array or object.
    Junk(Value),
    /// An unknown key beside the node.
    UnknownSibling(Value),
    /// The node removed (it keeps its default).
    Remove,
}

fn junk() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::from),
        "[a-z_]{0,12}".prop_map(Value::from),
        any::<i64>().prop_map(Value::from),
        any::<u64>().prop_map(Value::from),
    ];
    leaf.prop_recursive(2, 8, 4, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..6).prop_map(Value::from),
            prop::collection::btree_map("[a-z_]{1,10}", inner, 0..4)
                .prop_map(|m| Value::Object(m.into_iter().collect())),
        ]
    })
}

fn number() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(0.0),
        Just(-0.0),
        Just(1e-300),
        Just(-1e-300),
        Just(1e300),
        Just(-1e300),
        Just(f64::MAX),
        Just(f64::MIN_POSITIVE),
        -1e6..1e6f64,
        -2.0..2.0f64,
        any::<f64>().prop_filter("JSON numbers are finite", |x| x.is_finite()),
    ]
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        8 => prop_oneof![3 => 0.5..1.5f64, 1 => -2.0..4.0f64, 1 => Just(0.0)].prop_map(Edit::Scale),
        3 => number().prop_map(Edit::Number),
        2 => junk().prop_map(Edit::Junk),
        1 => junk().prop_map(Edit::UnknownSibling),
        2 => Just(Edit::Remove),
    ]
}

/// A configuration: the default tree in full or `{}`, then a few edits at
/// random real field paths.
fn arbitrary_config() -> impl Strategy<Value = Value> {
    let edits = prop::collection::vec((any::<prop::sample::Index>(), edit()), 0..5);
    (any::<bool>(), edits).prop_map(|(full, edits)| {
        let default = serde_json::to_value(SimConfig::default()).expect("serialises");
        let mut all = Vec::new();
        paths(&default, &mut Vec::new(), &mut all);
        let mut root = if full { default.clone() } else { json!({}) };
        for (index, edit) in edits {
            let path = index.get(&all);
            let d = path.iter().try_fold(&default, |d, s| match s {
                Step::Key(k) => d.get(k.as_str()),
                Step::Index(i) => d.get(*i),
            });
            let Some(d) = d.cloned() else { continue };
            let (last, parent) = path.split_last().expect("below the root");
            match edit {
                Edit::Remove | Edit::UnknownSibling(_) => {
                    let Some(p) = node_at(&mut root, &default, parent) else {
                        continue;
                    };
                    match (p, last, edit) {
                        (Value::Object(m), Step::Key(k), Edit::Remove) => {
                            m.remove(k);
                        }
                        (Value::Array(a), Step::Index(i), Edit::Remove) if *i < a.len() => {
                            a.remove(*i);
                        }
                        (Value::Object(m), _, Edit::UnknownSibling(v)) => {
                            m.insert("not_a_field".into(), v);
                        }
                        _ => {}
                    }
                }
                Edit::Scale(f) => {
                    let v = match &d {
                        Value::Number(n) if n.is_u64() => {
                            Value::from((n.as_f64().unwrap_or(0.0) * f).round().max(0.0) as u64)
                        }
                        Value::Number(n) => Value::from(n.as_f64().unwrap_or(0.0) * f),
                        other => other.clone(),
                    };
                    if let Some(n) = node_at(&mut root, &default, path) {
                        *n = v;
                    }
                }
                Edit::Number(x) => {
                    if let Some(n) = node_at(&mut root, &default, path) {
                        *n = Value::from(x);
                    }
                }
                Edit::Junk(v) => {
                    if let Some(n) = node_at(&mut root, &default, path) {
                        *n = v;
                    }
                }
            }
        }
        root
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, failure_persistence: None, ..ProptestConfig::default() })]

    /// Arbitrary JSON over the real field names gives a parse error, a
    /// validation error naming a field, or a simulator that steps; never a
    /// panic, and never a session longer than the step bound.
    #[test]
    fn arbitrary_configs_give_ok_or_a_clear_error(v in arbitrary_config(), seed in 0u64..1000) {
        let text = v.to_string();
        let Ok(config) = serde_json::from_str::<SimConfig>(&text) else {
            return Ok(());
        };
        let valid = config.validate();
        match Sim::new(config.clone(), seed) {
            Err(e) => {
                let field = valid.as_ref().err().map(|v| v.field().to_string()).unwrap_or_default();
                let msg = e.to_string();
                prop_assert!(!field.is_empty(), "validate passed but Sim::new failed: {msg}");
                prop_assert!(msg.contains(&field), "{msg}");
            }
            Ok(mut sim) => {
                prop_assert!(valid.is_ok());
                prop_assert!(config.max_exercise_time / config.dt <= MAX_STEPS as f64);
                for k in 0..5 {
                    let a = if k % 2 == 0 { 1.0 } else { -0.5 };
                    sim.step(&Setpoints::new([a, a, -a, a]));
                }
            }
        }
    }
}

/// `hydraulics.centre_return` reaches the engine: a boom raised and
/// lowered at a fifth of its stroke, 2 s each way (the pump swung out, the
/// boom taking part of its flow), loads the engine less when the surplus
/// returns at the bypass pressure than at the boom's — and both load it
/// above no-load.
#[test]
fn the_centre_return_option_changes_the_engine_load_of_a_working_boom() {
    let mean_torque = |v: Value| {
        let mut sim = build(&v).unwrap_or_else(|e| panic!("{v} refused: {e}"));
        let steps = (20.0 / sim.config().dt).round() as usize;
        let (mut sum, mut n) = (0.0, 0);
        for k in 0..steps {
            let t = k as f64 * sim.config().dt;
            let boom = if t % 4.0 < 2.0 { 0.2 } else { -0.2 };
            let out = sim.step(&Setpoints::new([0.0, boom, 0.0, 0.0]));
            // The last 8 s: the engine has started and run up.
            if k >= steps * 12 / 20 {
                sum += out.metrics.engine_torque;
                n += 1;
            }
        }
        sum / f64::from(n)
    };
    let throttled = mean_torque(json!({}));
    let negative = mean_torque(json!({"hydraulics": {"centre_return": "bypass_pressure"}}));
    let no_load = SimConfig::default().engine.no_load_torque;
    assert!(
        no_load < negative && negative < throttled - 20.0,
        "no-load {no_load}, bypass_pressure {negative}, load_pressure {throttled} N·m"
    );
}
