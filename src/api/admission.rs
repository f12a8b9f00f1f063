//! Who may open a session: the check a `hello` passes before the tick
//! driver builds anything.
//!
//! - An enrolled trainee (one holding a credential) must send it, in every
//!   mode: nobody opens sessions under an enrolled trainee's name.
//! - Closed enrolment (the default): only enrolled trainees.
//! - Open enrolment (`serve --open-enrolment`, demos): also unknown ids and
//!   trainees stored without a credential; a new id is created on first use
//!   (with the `hello`'s name — a later `hello` never renames it).

use crate::identity::credential_matches;
use crate::storage::{Storage, TraineeAccess};

/// Why a `hello` was refused.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Refusal {
    /// Not enrolled, or the credential is missing or wrong (the message
    /// says which, without telling whether a guessed credential was close).
    Unauthorized(String),
    /// Storage failed; logged, not shown.
    Internal,
}

/// The admission policy of a server.
#[derive(Debug, Clone)]
pub struct Admission {
    /// Stored trainees; `None` admits everyone (in-memory tests of the
    /// WebSocket logic).
    storage: Option<Storage>,
    /// Whether unknown and credential-less trainees may open sessions.
    open_enrolment: bool,
}

impl Admission {
    /// Check trainees against `storage`; `open_enrolment` as `serve
    /// --open-enrolment`.
    pub fn new(storage: Storage, open_enrolment: bool) -> Self {
        Self {
            storage: Some(storage),
            open_enrolment,
        }
    }

    /// Admit every `hello` without looking anything up (tests of the
    /// connection logic that run without a database).
    pub fn everyone() -> Self {
        Self {
            storage: None,
            open_enrolment: true,
        }
    }

    /// Whether unknown trainees are admitted.
    pub fn open_enrolment(&self) -> bool {
        self.open_enrolment
    }

    /// Admit `trainee_id` presenting `credential`, or say why not.
    pub async fn admit(&self, trainee_id: &str, credential: Option<&str>) -> Result<(), Refusal> {
        let Some(storage) = self.storage.clone() else {
            return Ok(());
        };
        let id = trainee_id.to_string();
        let access = tokio::task::spawn_blocking(move || storage.trainee_access(&id))
            .await
            .map_err(|e| {
                tracing::error!(error = %e, "admission task");
                Refusal::Internal
            })?
            .map_err(|e| {
                tracing::error!(error = %e, "admission lookup");
                Refusal::Internal
            })?;
        decide(&access, credential, self.open_enrolment)
    }
}

/// The policy itself, pure.
fn decide(
    access: &TraineeAccess,
    credential: Option<&str>,
    open_enrolment: bool,
) -> Result<(), Refusal> {
    match access {
        TraineeAccess::Enrolled {
            credential_hash, ..
        } => match credential {
            Some(c) if credential_matches(c, credential_hash) => Ok(()),
            Some(_) => Err(Refusal::Unauthorized(
                "wrong credential for this trainee".into(),
            )),
            None => Err(Refusal::Unauthorized(
                "this trainee is enrolled: send the credential from your instructor".into(),
            )),
        },
        TraineeAccess::NoCredential { .. } | TraineeAccess::Unknown if open_enrolment => Ok(()),
        TraineeAccess::NoCredential { .. } | TraineeAccess::Unknown => Err(Refusal::Unauthorized(
            "not enrolled: ask your instructor to enrol you".into(),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::identity::credential_hash;

    fn enrolled(code: &str) -> TraineeAccess {
        TraineeAccess::Enrolled {
            name: "Ann".into(),
            credential_hash: credential_hash(code),
        }
    }

    #[test]
    fn an_enrolled_trainee_needs_the_credential_in_every_mode() {
        for open in [false, true] {
            assert_eq!(decide(&enrolled("AB-CD"), Some("ab cd"), open), Ok(()));
            assert!(decide(&enrolled("AB-CD"), Some("AB-CE"), open).is_err());
            assert!(decide(&enrolled("AB-CD"), None, open).is_err());
        }
    }

    #[test]
    fn unknown_trainees_enter_only_under_open_enrolment() {
        let unknown = TraineeAccess::Unknown;
        let stored = TraineeAccess::NoCredential { name: "x".into() };
        assert!(decide(&unknown, None, false).is_err());
        assert!(decide(&stored, Some("anything"), false).is_err());
        assert_eq!(decide(&unknown, None, true), Ok(()));
        assert_eq!(decide(&stored, None, true), Ok(()));
    }
}
