-- See migrations/sqlite/0002_episode_recordings.sql.
ALTER TABLE recordings ADD COLUMN episode_idx BIGINT;
ALTER TABLE recordings ADD COLUMN evaluation_id BIGINT REFERENCES evaluations (id) ON DELETE CASCADE;
CREATE UNIQUE INDEX recordings_training_episode ON recordings (run_id, episode_idx) WHERE kind = 'training';
CREATE UNIQUE INDEX recordings_evaluation_trial ON recordings (evaluation_id, episode_idx) WHERE kind = 'evaluation';
