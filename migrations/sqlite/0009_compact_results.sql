-- Compact results and retention (docs/limits.md, "Storage").
-- When the mission was deleted: its result, parts and events are gone, the
-- row stays (its document, for replays and exports of the entries it
-- promoted, whose source_mission still names it); reads answer 410.
-- Added before `parts`, so that reading it never walks a blob's overflow pages.
ALTER TABLE missions ADD COLUMN deleted_at TEXT;
-- The heavy parts of an execution (events, trajectory, planner report) as one
-- zstd-compressed blob (server/src/store/compact.rs), `result` keeping the
-- light rest. NULL for results stored before: their `result` holds the whole
-- execution and their events are in mission_events (both are still read).
ALTER TABLE missions ADD COLUMN parts BLOB;
-- Retention sweeps read the ended missions not yet deleted, oldest first.
CREATE INDEX missions_live ON missions (id) WHERE deleted_at IS NULL;
CREATE INDEX missions_finished ON missions (finished_at) WHERE deleted_at IS NULL;
-- Leases of the store's own chores (the retention sweep): one process at a
-- time holds each, until `until_ms` (ms since the epoch), as missions' leases.
CREATE TABLE store_leases (
    name      TEXT PRIMARY KEY,
    owner     TEXT,
    until_ms  INTEGER NOT NULL DEFAULT 0
);
INSERT INTO store_leases (name) VALUES ('retention');
