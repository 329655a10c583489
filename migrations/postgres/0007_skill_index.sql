-- Retrieval by situation from an index in memory (docs/bank.md, "Retrieval
-- by situation"), kept in step across replicas by a change log: SQLite's
-- 0012_skill_index.sql. Incrementing the version row inside the writing
-- transaction locks it until that transaction ends, so versions commit in
-- order and a replica that reads version v sees every change up to it.
DROP TABLE bank_situations;

CREATE TABLE skill_index_version (
    id      BIGINT PRIMARY KEY CHECK (id = 1),
    version BIGINT NOT NULL
);
INSERT INTO skill_index_version (id, version) VALUES (1, 0);

CREATE TABLE skill_index_changes (
    version  BIGINT NOT NULL,
    entry_id BIGINT NOT NULL,
    PRIMARY KEY (version, entry_id)
);
