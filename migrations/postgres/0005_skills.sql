-- Skills, their situations, measured gains and the bounded library
-- (docs/bank.md, "Skills"): the columns of SQLite's 0010_skills.sql, and the
-- situation features as a plain table with B-tree indexes where SQLite
-- keeps an R*Tree.
ALTER TABLE bank_entries ADD COLUMN situation TEXT;
ALTER TABLE bank_entries ADD COLUMN layout TEXT;
ALTER TABLE bank_entries ADD COLUMN gain_sum DOUBLE PRECISION NOT NULL DEFAULT 0;
ALTER TABLE bank_entries ADD COLUMN gain_uses BIGINT NOT NULL DEFAULT 0;
ALTER TABLE bank_entries ADD COLUMN retired BIGINT NOT NULL DEFAULT 0;
CREATE INDEX bank_entries_library ON bank_entries (model, layout, retired);

CREATE TABLE bank_situations (
    id   BIGINT PRIMARY KEY REFERENCES bank_entries (id) ON DELETE CASCADE,
    b0   DOUBLE PRECISION NOT NULL,
    b1   DOUBLE PRECISION NOT NULL,
    q00  DOUBLE PRECISION NOT NULL,
    q01  DOUBLE PRECISION NOT NULL,
    q10  DOUBLE PRECISION NOT NULL,
    q11  DOUBLE PRECISION NOT NULL,
    q20  DOUBLE PRECISION NOT NULL,
    q21  DOUBLE PRECISION NOT NULL,
    q30  DOUBLE PRECISION NOT NULL,
    q31  DOUBLE PRECISION NOT NULL
);
CREATE INDEX bank_situations_b ON bank_situations (b0, q00);
CREATE INDEX bank_situations_q ON bank_situations (q00, q10);
