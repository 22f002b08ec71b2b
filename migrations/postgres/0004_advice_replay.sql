-- See migrations/sqlite/0004_advice_replay.sql.
ALTER TABLE advice ADD COLUMN transitions_json TEXT;
ALTER TABLE advice ADD COLUMN fed_before_episode BIGINT;
