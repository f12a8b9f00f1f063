-- excaval schema, version 2: where a session came from, as JSON (the
-- synthetic operator's skill profile; the imported file and its own score).
ALTER TABLE sessions ADD COLUMN origin TEXT;
