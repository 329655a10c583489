-- Skills, their situations, measured gains and the bounded library
-- (docs/bank.md, "Skills").
--
-- `situation` is the JSON situation of a skill (null for any other entry),
-- `layout` its sensor layout (`ring:<count>:<max_range>`); `gain_sum` and
-- `gain_uses` add up the gains measured at each use (the entry's `gain` is
-- their mean); `retired` marks a skill that fell out of its library: kept,
-- browsable, replayable, never retrieved.
ALTER TABLE bank_entries ADD COLUMN situation TEXT;
ALTER TABLE bank_entries ADD COLUMN layout TEXT;
ALTER TABLE bank_entries ADD COLUMN gain_sum REAL NOT NULL DEFAULT 0;
ALTER TABLE bank_entries ADD COLUMN gain_uses INTEGER NOT NULL DEFAULT 0;
ALTER TABLE bank_entries ADD COLUMN retired INTEGER NOT NULL DEFAULT 0;
CREATE INDEX bank_entries_library ON bank_entries (model, layout, retired);

-- Every retrievable (not retired) skill's situation features as a point of an
-- R*Tree: the goal bearing and the mean reading of each quarter of the ring
-- (mdle_wire::skill::Features). A box round a query's features holds every
-- situation within the query's distance, so `GET /v1/bank?situation=` reads
-- a box and computes exact distances for its entries only. Written by the
-- store (the features are computed in Rust), 32-bit floats rounded outward.
CREATE VIRTUAL TABLE bank_situations USING rtree (id, b0, b1, q00, q01, q10, q11, q20, q21, q30, q31);
