-- See migrations/sqlite/0003_validation_checkpoints.sql.
ALTER TABLE checkpoints ADD COLUMN source TEXT NOT NULL DEFAULT 'periodic';
ALTER TABLE checkpoints ADD COLUMN validation_success_rate DOUBLE PRECISION;
ALTER TABLE checkpoints ADD COLUMN validation_landing_distance_m DOUBLE PRECISION;
