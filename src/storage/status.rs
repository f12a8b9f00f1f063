//! A session's status: the one set of names the database, the `summary`
//! message and the REST reports share.

use serde::{Deserialize, Serialize};

/// Where a session stands. Serialised snake_case (`"time_up"`), which is
/// also what the `sessions.status` column holds, so the wire and the
/// database say the same thing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SessionStatus {
    /// Running (stored as such until it ends).
    Live,
    /// The course was completed.
    Completed,
    /// The exercise time ran out.
    TimeUp,
    /// The exercise failed (a limit of its rules was reached: the
    /// simulator's `fail_at_pole_touches`).
    Failed,
    /// The trainee ended it (`end`, or a `restart` of this attempt), or it
    /// was imported.
    Ended,
    /// The client went away, could not keep up, or the server stopped.
    Interrupted,
}

impl SessionStatus {
    /// Every status, in the order above.
    pub const ALL: [Self; 6] = [
        Self::Live,
        Self::Completed,
        Self::TimeUp,
        Self::Failed,
        Self::Ended,
        Self::Interrupted,
    ];

    /// The name as stored and sent (`time_up`, …).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Live => "live",
            Self::Completed => "completed",
            Self::TimeUp => "time_up",
            Self::Failed => "failed",
            Self::Ended => "ended",
            Self::Interrupted => "interrupted",
        }
    }
}

impl std::fmt::Display for SessionStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A name that is no [`SessionStatus`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown session status `{0}`")]
pub struct UnknownStatus(pub String);

impl std::str::FromStr for SessionStatus {
    type Err = UnknownStatus;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|status| status.as_str() == s)
            .ok_or_else(|| UnknownStatus(s.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_wire_name_is_the_stored_name_and_parses_back() {
        for status in SessionStatus::ALL {
            let json = serde_json::to_string(&status).expect("json");
            assert_eq!(json, format!("\"{}\"", status.as_str()));
            assert_eq!(status.as_str().parse::<SessionStatus>(), Ok(status));
            assert_eq!(
                serde_json::from_str::<SessionStatus>(&json).expect("decodes"),
                status
            );
        }
        assert_eq!(SessionStatus::TimeUp.to_string(), "time_up");
        assert!("timeup".parse::<SessionStatus>().is_err());
    }
}
