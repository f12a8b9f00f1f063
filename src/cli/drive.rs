//! `excaval drive`: scripted trainees driving a running server.

use anyhow::Context;

use excaval::operators::Style;

#[derive(clap::Args, Debug)]
pub struct DriveArgs {
    /// WebSocket URL of the server.
    #[arg(long, env = "EXCAVAL_URL", default_value = "ws://127.0.0.1:8080/ws")]
    pub url: String,
    /// Scripted operator style.
    #[arg(long, env = "EXCAVAL_OPERATOR", default_value = "smooth", value_parser = super::choice::<Style>(Style::NAMES))]
    pub operator: Style,
    /// Concurrent sessions.
    #[arg(long, env = "EXCAVAL_SESSIONS", default_value_t = 1)]
    pub sessions: usize,
    /// Course seed of the first session (session k gets seed + k).
    #[arg(long, env = "EXCAVAL_SEED", default_value_t = 1)]
    pub seed: u64,
    /// Give up on a session after this many seconds.
    #[arg(long, env = "EXCAVAL_TIMEOUT", default_value_t = 900)]
    pub timeout: u64,
    /// Drive as this (enrolled) trainee instead of `driver-<style>-<k>`
    /// (which needs a server with --open-enrolment).
    #[arg(long, env = "EXCAVAL_TRAINEE")]
    pub trainee: Option<String>,
    /// The trainee's credential from enrolment.
    #[arg(long, env = "EXCAVAL_CREDENTIAL", hide_env_values = true)]
    pub credential: Option<String>,
    /// Drive with a trained policy (a policy.json of `excaval ppo train`)
    /// instead of the scripted --operator; each session ends when the
    /// policy's episode would (every goal, or its step limit).
    #[arg(long, env = "EXCAVAL_POLICY")]
    pub policy: Option<std::path::PathBuf>,
    /// Print one JSON object per session.
    #[arg(long)]
    pub json: bool,
}

pub async fn drive(args: DriveArgs) -> anyhow::Result<()> {
    let policy = match &args.policy {
        Some(p) => Some(std::sync::Arc::new(excaval::ppo::PolicyFile::load(p)?)),
        None => None,
    };
    let config = excaval::scripted_clients::DriveConfig {
        policy,
        url: args.url,
        style: args.operator,
        sessions: args.sessions.max(1),
        seed: args.seed,
        timeout: std::time::Duration::from_secs(args.timeout),
        trainee: args.trainee,
        credential: args.credential,
    };
    let done = excaval::scripted_clients::run(&config)
        .await
        .context("driving")?;
    for s in &done {
        if args.json {
            println!("{}", serde_json::to_string(s)?);
        } else {
            println!(
                "{} {} score {:.0} steps {} states {}",
                s.session_id, s.status, s.score, s.steps, s.states
            );
        }
    }
    Ok(())
}
