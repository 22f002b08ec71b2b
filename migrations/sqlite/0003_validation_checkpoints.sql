-- The policy that training's validation keeps (learn's `validation`: the best
-- noise-free success over the test speeds on validation seeds) is stored as a
-- 'policy' checkpoint of source 'validation', with the figures that chose it.
-- Periodic checkpoints (every `checkpoint_every` episodes) keep source 'periodic';
-- "the latest policy" means the latest periodic one. Columns are only added, so
-- existing rows and every reference to them stay as they were.
ALTER TABLE checkpoints ADD COLUMN source TEXT NOT NULL DEFAULT 'periodic';
ALTER TABLE checkpoints ADD COLUMN validation_success_rate REAL;
ALTER TABLE checkpoints ADD COLUMN validation_landing_distance_m REAL;
