-- Training and evaluation episodes become replayable recordings.
-- A training episode has one recording per (run, episode): a resumed run that
-- recomputes an episode updates it in place and keeps its link. An evaluation
-- trial has one per (evaluation, trial index = condition * trials + trial).
ALTER TABLE recordings ADD COLUMN episode_idx INTEGER;
ALTER TABLE recordings ADD COLUMN evaluation_id INTEGER REFERENCES evaluations (id) ON DELETE CASCADE;
CREATE UNIQUE INDEX recordings_training_episode ON recordings (run_id, episode_idx) WHERE kind = 'training';
CREATE UNIQUE INDEX recordings_evaluation_trial ON recordings (evaluation_id, episode_idx) WHERE kind = 'evaluation';
