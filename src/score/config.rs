//! The model configuration a scorer runs, as users are shown it.

use serde::{Deserialize, Serialize};

use super::manifest;
use super::ReferenceKind;

/// The model configuration a scorer runs: what `excaval score`, the live
/// `welcome` and `/api/config` show, so a score is never read without
/// knowing which models gave it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelConfig {
    /// The pipeline's feature configuration (`--features`: `paper`,
    /// `instant`); `paper` for manifests older than the setting.
    pub configuration: String,
    /// Dynamics features, by Vortex name, in the window's column order.
    pub dynamic_features: Vec<String>,
    /// Safety features (infraction counters), by Vortex name.
    pub safety_features: Vec<String>,
    /// What the safety input counts: since the session began or within
    /// the window.
    pub safety_counts: manifest::SafetyCounts,
    /// What the dynamic score measures: prediction error or KL.
    pub dynamic_score: manifest::DynamicScore,
    /// Dynamics models whose display scores the dynamic score averages
    /// (an ensemble of initialisations; 1: a single model).
    #[serde(default = "one")]
    pub dynamic_members: usize,
    /// Model points per window.
    pub window: usize,
    /// Model rate, Hz.
    pub sample_rate_hz: f64,
    /// What the KL is taken against.
    pub reference: ReferenceKind,
    /// SHA-256 of the data the models were trained on (`sha256:…`).
    pub trained_on: String,
}

fn one() -> usize {
    1
}

impl ModelConfig {
    /// One line: "pace features (Engine Torque Average, …), window 32 at
    /// 1 Hz, dynamic score by KL, infractions since the
    /// session began, KL to the expert reference, trained on
    /// sha256:7292108c…".
    pub fn line(&self) -> String {
        let short: String = self.trained_on.chars().take(15).collect();
        format!(
            "{} features ({}), window {} at {} Hz, dynamic score by {}{}, infractions {}, KL to the {} reference, trained on {short}…",
            self.configuration,
            self.dynamic_features.join(", "),
            self.window,
            self.sample_rate_hz,
            match self.dynamic_score {
                manifest::DynamicScore::PredictionError => "prediction error",
                manifest::DynamicScore::Kl => "KL",
            },
            if self.dynamic_members > 1 {
                format!(" (mean of {} models)", self.dynamic_members)
            } else {
                String::new()
            },
            match self.safety_counts {
                manifest::SafetyCounts::Session => "since the session began",
                manifest::SafetyCounts::Window => "within the window",
            },
            self.reference.name(),
        )
    }
}
