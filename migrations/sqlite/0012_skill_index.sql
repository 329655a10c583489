-- Retrieval by situation from an index in memory (docs/bank.md, "Retrieval
-- by situation"), kept in step across processes by a change log.
--
-- The R*Tree of situation features is no longer read: the store holds every
-- retrievable skill's situation in memory, loaded from bank_entries (so the
-- skills stored before this migration need no backfill).
DROP TABLE bank_situations;

-- The version of the skill index: each transaction that makes a skill
-- retrievable or retires one increments it once and logs the entries it
-- changed under the new version. A store whose index is older re-reads
-- those entries as they now are.
CREATE TABLE skill_index_version (
    id      INTEGER PRIMARY KEY CHECK (id = 1),
    version INTEGER NOT NULL
);
INSERT INTO skill_index_version (id, version) VALUES (1, 0);

CREATE TABLE skill_index_changes (
    version  INTEGER NOT NULL,
    entry_id INTEGER NOT NULL,
    PRIMARY KEY (version, entry_id)
);
