-- Export and import of the bank (docs/bank.md, "Export and import").

-- The identity of this store, made once: exports carry it as their origin.
CREATE TABLE store_identity (
    id  TEXT NOT NULL
);
INSERT INTO store_identity (id) VALUES (lower(hex(randomblob(16))));

-- What was imported from which origin: the entry of the origin, the local
-- entry it merged into, and the origin's times_seen last counted, so that
-- importing the same export twice adds nothing the second time.
CREATE TABLE bank_imports (
    origin        TEXT NOT NULL,
    origin_entry  INTEGER NOT NULL,
    entry_id      INTEGER NOT NULL REFERENCES bank_entries (id),
    times_seen    INTEGER NOT NULL,
    PRIMARY KEY (origin, origin_entry)
) WITHOUT ROWID;
