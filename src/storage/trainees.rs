//! Enrolment: trainees an instructor registers, each with a credential
//! whose hash is stored ([`crate::identity`]).

use rusqlite::{params, OptionalExtension};
use serde::Serialize;

use super::{Storage, StorageError};
use crate::identity::{check_id, credential_hash, new_credential};

/// A trainee just enrolled, or given a new credential: the only time the
/// credential is seen in clear.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct Enrolment {
    /// Trainee id.
    pub id: String,
    /// Display name.
    pub name: String,
    /// The credential the trainee's `hello` must carry (shown once).
    pub credential: String,
}

/// What storage knows of a trainee trying to open a session.
#[derive(Debug, Clone, PartialEq)]
pub enum TraineeAccess {
    /// No trainee with this id.
    Unknown,
    /// Stored without a credential (open enrolment, an import, a population).
    NoCredential {
        /// Display name as stored.
        name: String,
    },
    /// Enrolled: the credential's SHA-256 (hex).
    Enrolled {
        /// Display name as stored.
        name: String,
        /// SHA-256 of the credential, hex.
        credential_hash: String,
    },
}

impl Storage {
    /// Enrol `id` as `name` with a fresh credential. A trainee stored
    /// without one (open enrolment, an import) is enrolled in place and
    /// keeps its sessions; the instructor's name replaces the stored one.
    /// Refused when the trainee already holds a credential.
    pub fn enrol(&self, id: &str, name: &str, now_ms: i64) -> Result<Enrolment, StorageError> {
        check_id("trainee id", id)?;
        let credential = new_credential();
        let hash = credential_hash(&credential);
        let mut conn = self.connect()?;
        let tx = conn.transaction().map_err(|e| self.err(e))?;
        let existing: Option<Option<String>> = tx
            .query_row(
                "SELECT credential_hash FROM trainees WHERE id = ?1",
                [id],
                |r| r.get(0),
            )
            .optional()
            .map_err(|e| self.err(e))?;
        match existing {
            Some(Some(_)) => return Err(StorageError::AlreadyEnrolled { id: id.into() }),
            Some(None) => tx.execute(
                "UPDATE trainees SET name = ?2, credential_hash = ?3, enrolled_ms = ?4 WHERE id = ?1",
                params![id, name, hash, now_ms],
            ),
            None => tx.execute(
                "INSERT INTO trainees (id, name, created_ms, credential_hash, enrolled_ms)
                 VALUES (?1, ?2, ?3, ?4, ?3)",
                params![id, name, now_ms, hash],
            ),
        }
        .map_err(|e| self.err(e))?;
        tx.commit().map_err(|e| self.err(e))?;
        Ok(Enrolment {
            id: id.into(),
            name: name.into(),
            credential,
        })
    }

    /// A new credential for an enrolled (or stored) trainee; the previous
    /// one stops working. `None` when there is no such trainee.
    pub fn reissue_credential(
        &self,
        id: &str,
        now_ms: i64,
    ) -> Result<Option<Enrolment>, StorageError> {
        let credential = new_credential();
        let hash = credential_hash(&credential);
        let conn = self.connect()?;
        let name: Option<String> = conn
            .query_row(
                "UPDATE trainees SET credential_hash = ?2, enrolled_ms = COALESCE(enrolled_ms, ?3)
                 WHERE id = ?1 RETURNING name",
                params![id, hash, now_ms],
                |r| r.get(0),
            )
            .optional()
            .map_err(|e| self.err(e))?;
        Ok(name.map(|name| Enrolment {
            id: id.into(),
            name,
            credential,
        }))
    }

    /// What a `hello` for `id` has to prove.
    pub fn trainee_access(&self, id: &str) -> Result<TraineeAccess, StorageError> {
        let conn = self.connect()?;
        let row: Option<(String, Option<String>)> = conn
            .query_row(
                "SELECT name, credential_hash FROM trainees WHERE id = ?1",
                [id],
                |r| Ok((r.get(0)?, r.get(1)?)),
            )
            .optional()
            .map_err(|e| self.err(e))?;
        Ok(match row {
            None => TraineeAccess::Unknown,
            Some((name, None)) => TraineeAccess::NoCredential { name },
            Some((name, Some(credential_hash))) => TraineeAccess::Enrolled {
                name,
                credential_hash,
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::identity::credential_matches;

    #[test]
    fn enrolment_stores_only_a_hash_refuses_twice_and_reissues() {
        let dir = tempfile::tempdir().expect("tmp");
        let s = Storage::open(&dir.path().join("t.db")).expect("db");
        assert_eq!(s.trainee_access("ann").expect("q"), TraineeAccess::Unknown);
        let e = s.enrol("ann", "Ann", 1).expect("enrolled");
        let TraineeAccess::Enrolled {
            name,
            credential_hash,
        } = s.trainee_access("ann").expect("q")
        else {
            panic!("enrolled")
        };
        assert_eq!(name, "Ann");
        assert_ne!(credential_hash, e.credential, "only the hash is stored");
        assert!(credential_matches(&e.credential, &credential_hash));
        assert!(matches!(
            s.enrol("ann", "Other", 2),
            Err(StorageError::AlreadyEnrolled { .. })
        ));
        let again = s.reissue_credential("ann", 3).expect("q").expect("known");
        let TraineeAccess::Enrolled {
            credential_hash, ..
        } = s.trainee_access("ann").expect("q")
        else {
            panic!("enrolled")
        };
        assert!(
            !credential_matches(&e.credential, &credential_hash),
            "revoked"
        );
        assert!(credential_matches(&again.credential, &credential_hash));
        assert!(s.reissue_credential("nobody", 4).expect("q").is_none());
        assert!(matches!(
            s.enrol("<script>", "x", 5),
            Err(StorageError::Id(_))
        ));
    }
}
