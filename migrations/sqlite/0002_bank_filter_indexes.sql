-- Every filter of GET /v1/bank with either sort is served by an index that
-- yields the rows in page order, so that a page costs its own rows even when
-- the filter matches few entries (a rare kind or alphabet would otherwise walk
-- the whole Θ or id order). Already there: (kind, id), (model, theta, id),
-- (alphabet_id, id), (world_id, id), (theta, id).
CREATE INDEX bank_entries_kind_theta ON bank_entries (kind, theta, id);
CREATE INDEX bank_entries_model_id ON bank_entries (model, id);
CREATE INDEX bank_entries_alphabet_theta ON bank_entries (alphabet_id, theta, id);
CREATE INDEX bank_entries_world_theta ON bank_entries (world_id, theta, id);
