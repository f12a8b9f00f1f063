-- excaval schema, version 3: enrolment. An enrolled trainee has a
-- credential (only its SHA-256 is stored) that their `hello` must carry.
-- NULL: a trainee created by an open-enrolment hello, an import or a
-- synthetic population; the instructor may enrol them later.
ALTER TABLE trainees ADD COLUMN credential_hash TEXT;
ALTER TABLE trainees ADD COLUMN enrolled_ms INTEGER;
