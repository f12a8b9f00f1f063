-- excaval schema, version 1.
CREATE TABLE trainees (
    id          TEXT PRIMARY KEY,
    name        TEXT NOT NULL,
    created_ms  INTEGER NOT NULL
);

CREATE TABLE sessions (
    id          TEXT PRIMARY KEY,
    trainee_id  TEXT NOT NULL REFERENCES trainees(id),
    exercise    TEXT NOT NULL,
    seed        INTEGER NOT NULL,
    started_ms  INTEGER NOT NULL,
    ended_ms    INTEGER,
    -- live, completed, time_up, ended, interrupted
    status      TEXT NOT NULL,
    score       REAL,
    expert      INTEGER,
    -- live, synthetic or imported
    source      TEXT NOT NULL,
    token       TEXT,
    steps       INTEGER,
    summary     TEXT
);
CREATE INDEX sessions_by_trainee ON sessions(trainee_id, started_ms);

-- Every Vortex-named metric at the scoring rate, as a JSON object.
CREATE TABLE samples (
    session_id  TEXT NOT NULL REFERENCES sessions(id),
    step        INTEGER NOT NULL,
    time        REAL NOT NULL,
    metrics     TEXT NOT NULL,
    PRIMARY KEY (session_id, step)
);

CREATE TABLE events (
    session_id  TEXT NOT NULL REFERENCES sessions(id),
    step        INTEGER NOT NULL,
    time        REAL NOT NULL,
    kind        TEXT NOT NULL,
    detail      TEXT NOT NULL
);
CREATE INDEX events_by_session ON events(session_id, step);

CREATE TABLE scores (
    session_id  TEXT NOT NULL REFERENCES sessions(id),
    step        INTEGER NOT NULL,
    time        REAL NOT NULL,
    rubric      REAL NOT NULL,
    delta       REAL NOT NULL,
    dynamic     REAL,
    safety      REAL,
    PRIMARY KEY (session_id, step)
);
