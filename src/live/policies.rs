//! The trained policies a server offers to pilot sessions (`serve
//! --policies DIR`): every `*.json` policy file of one folder, loaded and
//! checked once at start-up, by name (the file stem).
//!
//! An instructor puts the files there; a trainee's HUD lists them (`GET
//! /api/policies`) and opens a session one of them drives (`hello.pilot`).
//! A file that does not load, does not fit the excavator, or whose stem
//! breaks the id rule is left out with a warning: a bad file never stops
//! the server, and a missing folder means no policies.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use crate::ppo::excavator::ExcavatorConfig;
use crate::ppo::pilot::PolicyPilot;
use crate::ppo::{PolicyFile, PpoError};

/// One policy on offer: its file, checked, and the settings it was trained
/// in.
#[derive(Debug)]
pub struct OfferedPolicy {
    /// Its name: the file stem, an id ([`crate::identity::check_id`]).
    pub name: String,
    /// The policy file.
    pub file: PolicyFile,
    /// The environment settings recorded in it.
    pub config: ExcavatorConfig,
}

impl OfferedPolicy {
    /// `file` under `name`, when the name is an id and the file can pilot a
    /// session ([`PolicyPilot::check`]).
    pub fn new(name: &str, file: PolicyFile) -> Result<Self, PpoError> {
        crate::identity::check_id("policy name", name)
            .map_err(|e| PpoError::Config(e.to_string()))?;
        let config = PolicyPilot::check(&file)?;
        Ok(Self {
            name: name.to_string(),
            file,
            config,
        })
    }
}

/// The policies on offer, by name; cheap to clone (shared).
#[derive(Debug, Clone, Default)]
pub struct Policies(Arc<BTreeMap<String, Arc<OfferedPolicy>>>);

impl Policies {
    /// These policies (a later one of the same name replaces an earlier).
    pub fn new(policies: impl IntoIterator<Item = OfferedPolicy>) -> Self {
        Self(Arc::new(
            policies
                .into_iter()
                .map(|p| (p.name.clone(), Arc::new(p)))
                .collect(),
        ))
    }

    /// Every `*.json` file of `dir` that loads ([`PolicyFile::load`]) and
    /// can pilot a session, by file stem. What is left out is logged as a
    /// warning; a missing folder is no policies (logged as information).
    pub fn load(dir: &Path) -> Self {
        let entries = match std::fs::read_dir(dir) {
            Ok(e) => e,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                tracing::info!(dir = %dir.display(), "no policies folder: no sessions can be piloted");
                return Self::default();
            }
            Err(e) => {
                tracing::warn!(dir = %dir.display(), error = %e, "cannot read the policies folder: no policies");
                return Self::default();
            }
        };
        let mut paths: Vec<_> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == "json"))
            .collect();
        paths.sort();
        let mut offered = Vec::new();
        for path in paths {
            let name = path.file_stem().and_then(|s| s.to_str()).unwrap_or("");
            match PolicyFile::load(&path).and_then(|f| OfferedPolicy::new(name, f)) {
                Ok(p) => offered.push(p),
                Err(e) => {
                    tracing::warn!(file = %path.display(), error = %e, "policy left out");
                }
            }
        }
        let policies = Self::new(offered);
        if !policies.is_empty() {
            tracing::info!(dir = %dir.display(), policies = ?policies.names(), "policies loaded");
        }
        policies
    }

    /// The policy named `name`.
    pub fn get(&self, name: &str) -> Option<Arc<OfferedPolicy>> {
        self.0.get(name).cloned()
    }

    /// Every policy, by name.
    pub fn iter(&self) -> impl Iterator<Item = &OfferedPolicy> {
        self.0.values().map(|p| p.as_ref())
    }

    /// Their names, sorted.
    pub fn names(&self) -> Vec<&str> {
        self.0.keys().map(String::as_str).collect()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ppo::{Hyper, Learner};

    fn file(config: &ExcavatorConfig, obs: usize) -> PolicyFile {
        let hyper = Hyper {
            hidden: vec![4],
            ..Hyper::default()
        };
        let learner = Learner::new(obs, 4, hyper, 3);
        PolicyFile::from_learner(&learner, serde_json::to_value(config).expect("json"))
    }

    #[test]
    fn a_folder_offers_its_good_files_by_stem_and_leaves_the_rest_out() {
        let dir = tempfile::tempdir().expect("tmp");
        let paper = ExcavatorConfig {
            max_steps: 30,
            ..Default::default()
        };
        file(&paper, 19)
            .save(&dir.path().join("reach.json"))
            .expect("save");
        // The wrong width for its observation, a bad stem, not JSON, not a
        // policy, another extension.
        file(&paper, 22)
            .save(&dir.path().join("wide.json"))
            .expect("save");
        file(&paper, 19)
            .save(&dir.path().join("a b.json"))
            .expect("save");
        std::fs::write(dir.path().join("broken.json"), "{").expect("write");
        std::fs::write(dir.path().join("other.json"), "{\"format\":1}").expect("write");
        file(&paper, 19)
            .save(&dir.path().join("reach.txt"))
            .expect("save");
        std::fs::create_dir(dir.path().join("folder.json")).expect("mkdir");
        let p = Policies::load(dir.path());
        assert_eq!(p.names(), ["reach"]);
        let reach = p.get("reach").expect("offered");
        assert_eq!(reach.config.max_steps, 30);
        assert!(p.get("wide").is_none() && p.get("a b").is_none());
    }

    #[test]
    fn a_missing_folder_is_no_policies() {
        let dir = tempfile::tempdir().expect("tmp");
        assert!(Policies::load(&dir.path().join("absent")).is_empty());
    }

    #[test]
    fn a_goal_policy_needs_the_goal_width() {
        let goal = ExcavatorConfig {
            observation: crate::ppo::excavator::ObsKind::Goal,
            ..Default::default()
        };
        assert!(OfferedPolicy::new("g", file(&goal, 22)).is_ok());
        assert!(OfferedPolicy::new("g", file(&goal, 19)).is_err());
        let bad_env = PolicyFile {
            env: serde_json::json!({"max_steps": 0}),
            ..file(&goal, 22)
        };
        assert!(OfferedPolicy::new("g", bad_env).is_err());
    }
}
