-- API keys (docs/http.md, "Keys and scopes"): only the SHA-256 of each
-- secret is stored (hex), never the secret; `scopes` is space-separated
-- (`read submit admin`); a revoked key keeps its row (missions name it).
CREATE TABLE api_keys (
    id            INTEGER PRIMARY KEY AUTOINCREMENT,
    name          TEXT NOT NULL,
    scopes        TEXT NOT NULL,
    secret_hash   TEXT NOT NULL,
    created_at    TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    last_used_at  TEXT,
    revoked_at    TEXT
);
-- The key that submitted a mission (null: the bootstrap token or no token),
-- with its name at the time; the index counts a key's missions in the queue.
ALTER TABLE missions ADD COLUMN submitted_key_id INTEGER REFERENCES api_keys (id);
ALTER TABLE missions ADD COLUMN submitted_key_name TEXT;
CREATE INDEX missions_submitted_key ON missions (submitted_key_id, status);
