-- See migrations/sqlite/0006_run_notes.sql.
ALTER TABLE runs ADD COLUMN notes TEXT NOT NULL DEFAULT '';
