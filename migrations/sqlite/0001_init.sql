-- The MDLe behavior bank: stored documents, missions, the bank and what planners learn.
-- Times are RFC 3339 UTC text; JSON documents are TEXT.

CREATE TABLE alphabets (
    id          INTEGER PRIMARY KEY AUTOINCREMENT,
    name        TEXT NOT NULL,
    document    TEXT NOT NULL,
    created_at  TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);

CREATE TABLE worlds (
    id          INTEGER PRIMARY KEY AUTOINCREMENT,
    name        TEXT NOT NULL,
    document    TEXT NOT NULL,
    created_at  TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);

CREATE TABLE missions (
    id               INTEGER PRIMARY KEY AUTOINCREMENT,
    name             TEXT NOT NULL,
    document         TEXT NOT NULL,
    status           TEXT NOT NULL CHECK (status IN ('queued', 'running', 'succeeded', 'failed', 'cancelled')),
    outcome          TEXT,
    message          TEXT,
    -- The execution without its events (those are in mission_events).
    result           TEXT,
    world_id         INTEGER REFERENCES worlds (id),
    alphabet_id      INTEGER REFERENCES alphabets (id),
    idempotency_key  TEXT UNIQUE,
    -- How many times a worker started it (restarts re-queue unfinished missions).
    attempts         INTEGER NOT NULL DEFAULT 0,
    created_at       TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    started_at       TEXT,
    finished_at      TEXT
);
CREATE INDEX missions_status ON missions (status, id);

CREATE TABLE mission_events (
    mission_id  INTEGER NOT NULL REFERENCES missions (id) ON DELETE CASCADE,
    seq         INTEGER NOT NULL,
    event       TEXT NOT NULL,
    PRIMARY KEY (mission_id, seq)
) WITHOUT ROWID;

CREATE TABLE bank_entries (
    id              INTEGER PRIMARY KEY AUTOINCREMENT,
    key             TEXT NOT NULL,
    kind            TEXT NOT NULL CHECK (kind IN ('behavior', 'partial_plan')),
    name            TEXT NOT NULL,
    model           TEXT NOT NULL,
    alphabet_id     INTEGER REFERENCES alphabets (id),
    world_id        INTEGER REFERENCES worlds (id),
    body            TEXT NOT NULL,
    performance     TEXT NOT NULL,
    theta           REAL NOT NULL,
    effect          TEXT NOT NULL,
    interrupts      TEXT NOT NULL,
    source_mission  INTEGER NOT NULL REFERENCES missions (id),
    start_state     TEXT NOT NULL,
    start_time      REAL NOT NULL,
    end_state       TEXT NOT NULL,
    times_seen      INTEGER NOT NULL DEFAULT 1,
    times_used      INTEGER NOT NULL DEFAULT 0,
    created_at      TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);
CREATE UNIQUE INDEX bank_entries_key ON bank_entries (key);
CREATE INDEX bank_entries_theta ON bank_entries (theta, id);
CREATE INDEX bank_entries_kind ON bank_entries (kind, id);
CREATE INDEX bank_entries_model_theta ON bank_entries (model, theta, id);
CREATE INDEX bank_entries_alphabet ON bank_entries (alphabet_id, id);
CREATE INDEX bank_entries_world ON bank_entries (world_id, id);

CREATE TABLE bank_log (
    id          INTEGER PRIMARY KEY AUTOINCREMENT,
    mission_id  INTEGER NOT NULL REFERENCES missions (id),
    kind        TEXT NOT NULL,
    name        TEXT NOT NULL,
    path        TEXT NOT NULL,
    reason      TEXT NOT NULL,
    message     TEXT NOT NULL,
    entry_id    INTEGER REFERENCES bank_entries (id),
    created_at  TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);
CREATE INDEX bank_log_mission ON bank_log (mission_id, id);

-- What planner missions learned in a stored world (§6.5.3), opaque JSON, replaced after each run.
CREATE TABLE world_memory (
    world_id    INTEGER PRIMARY KEY REFERENCES worlds (id),
    memory      TEXT NOT NULL,
    mission_id  INTEGER NOT NULL REFERENCES missions (id),
    updated_at  TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);
