-- Compact results and retention: as migrations/sqlite/0009_compact_results.sql.
-- Deleted missions keep their row (the bank's source_mission), not their result.
ALTER TABLE missions ADD COLUMN deleted_at TEXT;
-- The heavy parts of an execution (events, trajectory, planner report) as one
-- zstd-compressed blob; NULL for results stored before (read as they are).
ALTER TABLE missions ADD COLUMN parts BYTEA;
CREATE INDEX missions_live ON missions (id) WHERE deleted_at IS NULL;
CREATE INDEX missions_finished ON missions (finished_at) WHERE deleted_at IS NULL;
-- Leases of the store's own chores (the retention sweep), as missions' leases.
CREATE TABLE store_leases (
    name      TEXT PRIMARY KEY,
    owner     TEXT,
    until_ms  BIGINT NOT NULL DEFAULT 0
);
INSERT INTO store_leases (name) VALUES ('retention');
-- A compressed blob is not compressed again by TOAST.
ALTER TABLE missions ALTER COLUMN parts SET STORAGE EXTERNAL;
