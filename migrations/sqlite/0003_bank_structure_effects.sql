-- Near-duplicate groups and queries by effect (docs/bank.md).
--
-- `structure` is an entry's canonical key without the α and β of its scaled
-- atoms (the same atoms in the same order): entries of one structure whose
-- effects agree within the group tolerances are near-duplicates. Entries
-- stored before this migration get theirs when the store opens.
ALTER TABLE bank_entries ADD COLUMN structure TEXT;
CREATE INDEX bank_entries_structure ON bank_entries (structure);

-- Every entry's effect (dx, dy, dtheta) as a point of an R*Tree, kept equal to
-- bank_entries.effect by the triggers below: `GET /v1/bank?near=` and the
-- near-duplicate search read boxes of it instead of the whole bank. The tree
-- holds 32-bit floats rounded outward, so a box query never misses an entry;
-- exact distances are computed from `effect`.
CREATE VIRTUAL TABLE bank_effects USING rtree (id, dx0, dx1, dy0, dy1, dth0, dth1);

INSERT INTO bank_effects (id, dx0, dx1, dy0, dy1, dth0, dth1)
SELECT id,
       json_extract(effect, '$.dx'), json_extract(effect, '$.dx'),
       json_extract(effect, '$.dy'), json_extract(effect, '$.dy'),
       json_extract(effect, '$.dtheta'), json_extract(effect, '$.dtheta')
FROM bank_entries;

CREATE TRIGGER bank_effects_insert AFTER INSERT ON bank_entries
BEGIN
    INSERT INTO bank_effects (id, dx0, dx1, dy0, dy1, dth0, dth1) VALUES (
        NEW.id,
        json_extract(NEW.effect, '$.dx'), json_extract(NEW.effect, '$.dx'),
        json_extract(NEW.effect, '$.dy'), json_extract(NEW.effect, '$.dy'),
        json_extract(NEW.effect, '$.dtheta'), json_extract(NEW.effect, '$.dtheta'));
END;

CREATE TRIGGER bank_effects_update AFTER UPDATE OF effect ON bank_entries
BEGIN
    UPDATE bank_effects SET
        dx0 = json_extract(NEW.effect, '$.dx'), dx1 = json_extract(NEW.effect, '$.dx'),
        dy0 = json_extract(NEW.effect, '$.dy'), dy1 = json_extract(NEW.effect, '$.dy'),
        dth0 = json_extract(NEW.effect, '$.dtheta'), dth1 = json_extract(NEW.effect, '$.dtheta')
    WHERE id = NEW.id;
END;

CREATE TRIGGER bank_effects_delete AFTER DELETE ON bank_entries
BEGIN
    DELETE FROM bank_effects WHERE id = OLD.id;
END;
