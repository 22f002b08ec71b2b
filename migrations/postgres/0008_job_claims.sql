-- See migrations/sqlite/0008_job_claims.sql.
ALTER TABLE runs ADD COLUMN claimed_by TEXT;
ALTER TABLE runs ADD COLUMN lease_expires_at TEXT;
ALTER TABLE evaluations ADD COLUMN claimed_by TEXT;
ALTER TABLE evaluations ADD COLUMN lease_expires_at TEXT;
