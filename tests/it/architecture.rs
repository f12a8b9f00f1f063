//! The architecture's invariants, checked on the source (docs/ARCHITECTURE.md
//! says why each holds): which module may use which, the simulator without
//! clock or I/O, rapier behind four files, clap only in the binary.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

const SRC: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/src");

/// Every `.rs` file under `dir`, recursively.
fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for entry in std::fs::read_dir(&d).expect("readable source folder") {
            let path = entry.expect("entry").path();
            if path.is_dir() {
                todo.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") {
                out.push(path);
            }
        }
    }
    out.sort();
    out
}

/// The top-level library module a source file belongs to (`None`: the
/// binary, `lib.rs`).
fn module_of(path: &Path) -> Option<String> {
    let rel = path.strip_prefix(SRC).ok()?;
    let first = rel.components().next()?.as_os_str().to_str()?;
    let name = first.trim_end_matches(".rs");
    (!matches!(name, "main" | "lib" | "cli")).then(|| name.to_string())
}

/// The code of a file without its `#[cfg(test)]` module and comments.
fn code(path: &Path) -> String {
    let text = std::fs::read_to_string(path).expect("readable");
    let text = text.split("#[cfg(test)]").next().unwrap_or("");
    text.lines()
        .filter(|l| {
            let t = l.trim_start();
            !t.starts_with("//")
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The `crate::<module>` paths a file's code names (with `api::protocol`
/// told apart from the rest of `api`).
fn uses(code: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for (i, _) in code.match_indices("crate::") {
        let rest = &code[i + "crate::".len()..];
        let name: String = rest
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
            .collect();
        if name.is_empty() {
            continue;
        }
        // The crate root's re-exports name their modules.
        let name = match name.as_str() {
            "Rubric" => "rubric".to_string(),
            "Sim" | "SimConfig" | "Setpoints" | "StepOutput" => "sim".to_string(),
            _ => name,
        };
        if name == "api" && rest.starts_with("api::protocol") {
            out.insert("api::protocol".to_string());
        } else {
            out.insert(name);
        }
    }
    out
}

/// Layering: what each library module may use. From the bottom: the
/// simulator and the rules; the operators, files and scorer on them;
/// storage of records; the live tick driver; the HTTP/WebSocket API; the
/// server that wires them.
fn allowed() -> BTreeMap<&'static str, &'static [&'static str]> {
    BTreeMap::from([
        ("choices", &[][..]),
        ("identity", &[][..]),
        ("stats", &[][..]),
        ("svg", &[][..]),
        ("rubric", &[][..]),
        ("sim", &["rubric", "choices"][..]),
        ("score", &["sim", "rubric", "stats", "choices"][..]),
        // The stored summary records the rubric's deductions as they are.
        ("storage", &["identity", "rubric"][..]),
        (
            "operators",
            &[
                "sim", "rubric", "stats", "choices", "score", "storage", "identity",
            ][..],
        ),
        (
            "vortex",
            &[
                "sim", "rubric", "choices", "identity", "score", "storage", "stats",
            ][..],
        ),
        // The fidelity report runs a population and reads Vortex files.
        (
            "fidelity",
            &["sim", "score", "stats", "operators", "vortex", "svg"][..],
        ),
        // PPO trains in the simulator with the live scorer as reward, and
        // starts episodes along the course from the scripted expert's drive;
        // a warm start fingerprints its source (`identity::sha256_hex`).
        (
            "ppo",
            &["sim", "score", "choices", "svg", "operators", "identity"][..],
        ),
        // The tick threads build protocol frames once and share them (Arc);
        // a piloted session runs a trained policy (`ppo::pilot`).
        (
            "live",
            &[
                "sim",
                "score",
                "storage",
                "identity",
                "rubric",
                "ppo",
                "api::protocol",
            ][..],
        ),
        (
            "api",
            &[
                "sim",
                "rubric",
                "score",
                "storage",
                "identity",
                "live",
                "vortex",
                "api::protocol",
            ][..],
        ),
        (
            "scripted_clients",
            &["sim", "operators", "ppo", "api::protocol"][..],
        ),
        (
            "server",
            &["api", "api::protocol", "live", "storage", "identity"][..],
        ),
    ])
}

#[test]
fn modules_use_only_the_layers_below_them() {
    let allowed = allowed();
    let mut violations = Vec::new();
    for path in rust_files(Path::new(SRC)) {
        let Some(module) = module_of(&path) else {
            continue;
        };
        // Unit tests in files of their own may use anything.
        if path.to_string_lossy().ends_with("_tests.rs") {
            continue;
        }
        let Some(ok) = allowed.get(module.as_str()) else {
            violations.push(format!(
                "{}: module `{module}` is not in the layering table",
                path.display()
            ));
            continue;
        };
        for used in uses(&code(&path)) {
            let own = used == module || (module == "api" && used == "api::protocol");
            if !own && !ok.contains(&used.as_str()) {
                violations.push(format!("{}: `{module}` uses `{used}`", path.display()));
            }
        }
    }
    assert!(
        violations.is_empty(),
        "layering broken:\n{}",
        violations.join("\n")
    );
}

#[test]
fn the_simulator_knows_no_clock_and_no_io() {
    for path in rust_files(&Path::new(SRC).join("sim")) {
        let code = code(&path);
        for forbidden in [
            "std::time",
            "Instant",
            "SystemTime",
            "std::fs",
            "std::net",
            "tokio",
            "std::thread",
            "println!",
        ] {
            assert!(
                !code.contains(forbidden),
                "{} uses {forbidden}",
                path.display()
            );
        }
    }
}

#[test]
fn rapier_stays_behind_four_files_of_the_simulator() {
    let allowed = ["world.rs", "multibody.rs", "props.rs", "convert.rs"];
    for path in rust_files(Path::new(SRC)) {
        let code = code(&path);
        if code.contains("rapier3d") {
            let in_sim = path.parent().is_some_and(|p| p.ends_with("sim"));
            let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
            assert!(
                in_sim && allowed.contains(&name),
                "{} uses rapier",
                path.display()
            );
        }
    }
}

#[test]
fn only_the_binary_knows_the_command_line() {
    for path in rust_files(Path::new(SRC)) {
        if module_of(&path).is_none() {
            continue;
        }
        assert!(
            !code(&path).contains("clap"),
            "{} uses clap",
            path.display()
        );
    }
}
