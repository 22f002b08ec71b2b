-- See migrations/sqlite/0005_run_error_kind.sql.
ALTER TABLE runs ADD COLUMN error_kind TEXT;
