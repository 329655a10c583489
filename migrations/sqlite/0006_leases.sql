-- Leases and cancels for the shared queue (docs/limits.md, "Many replicas"):
-- the process running a mission and until when (ms since the epoch),
-- renewed while it runs; a cancel asked while it runs.
ALTER TABLE missions ADD COLUMN lease_owner TEXT;
ALTER TABLE missions ADD COLUMN lease_until INTEGER;
ALTER TABLE missions ADD COLUMN cancel_requested INTEGER NOT NULL DEFAULT 0;
