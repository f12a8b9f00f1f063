//! `GET /api/config`: what the pages need to know of this server, from the
//! one place each fact lives — the expert rule (the rubric), the expert
//! ranges (the scorer's manifest, else the paper's), the engine's rated
//! power and the frame rates (the simulator configuration); `GET
//! /api/policies`: the trained policies a session may be piloted by. No
//! secrets, so no token.

use axum::extract::State;
use axum::Json;
use serde::Serialize;

use super::types::{PolicyInfo, PolicyList};
use super::AppState;
use crate::api::protocol::EngineDial;
use crate::rubric::ExpertRule;
use crate::score::ranges::{expert_ranges, ExpertRange};

/// The pages' configuration.
#[derive(Debug, Clone, Serialize)]
pub struct PageConfig {
    /// Who is an expert: a completed course above the threshold.
    pub expert_rule: ExpertRule,
    /// Expert ranges of the engine averages.
    pub expert_ranges: Vec<ExpertRange>,
    /// The power that reads as 100 % load, W (the HUD's load gauge is a
    /// share of it).
    pub rated_power_w: f64,
    /// The engine-speed dial: its detents and the session's starting one.
    pub engine_dial: EngineDial,
    /// Physics step, s.
    pub dt: f64,
    /// `state` frames per second.
    pub state_hz: f64,
    /// `score` frames per second.
    pub score_hz: f64,
    /// Whether trainees who are not enrolled may open sessions.
    pub open_enrolment: bool,
    /// The learned scorer's model configuration, `null` rubric-only.
    pub scorer: Option<crate::score::ModelConfig>,
}

/// The configuration of the server behind `state`.
pub fn page_config(state: &AppState) -> PageConfig {
    let live = state.hub.config();
    let dt = live.sim.dt;
    PageConfig {
        expert_rule: crate::Rubric::arc_swipe().expert_rule(),
        expert_ranges: expert_ranges(state.scorer.as_ref()),
        rated_power_w: live.sim.engine.power_reference,
        engine_dial: EngineDial::of(&live.sim.engine),
        dt,
        state_hz: 1.0 / (dt * live.state_every as f64),
        score_hz: 1.0 / (dt * live.score_every as f64),
        open_enrolment: state.admission.open_enrolment(),
        scorer: state.scorer.as_ref().map(crate::score::Scorer::config),
    }
}

/// The pages' configuration (`GET /api/config`).
#[utoipa::path(get, path = "/api/config", tag = "service",
    responses((status = 200, description = "The expert rule and ranges, the rated power, the frame rates, whether enrolment is open", content_type = "application/json")))]
pub(super) async fn config(State(state): State<AppState>) -> Json<PageConfig> {
    Json(page_config(&state))
}

/// The trained policies a session may be piloted by (`GET /api/policies`).
#[utoipa::path(get, path = "/api/policies", tag = "service",
    responses((status = 200, description = "The policies of the server's policies folder that `hello.pilot` may name, by name", body = PolicyList)))]
pub(super) async fn policies(State(state): State<AppState>) -> Json<PolicyList> {
    let policies = state
        .hub
        .config()
        .policies
        .iter()
        .map(PolicyInfo::from)
        .collect();
    Json(PolicyList { policies })
}
