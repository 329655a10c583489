-- The structure of a bank entry no longer holds the constants of its ξ and
-- goal (docs/bank.md, "Near-duplicate groups"): clear it, and the store
-- recomputes it from each entry's key at start-up (backfill_structures).
UPDATE bank_entries SET structure = NULL;
