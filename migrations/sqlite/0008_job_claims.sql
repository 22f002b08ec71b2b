-- Job claims: a worker process (`landing-lab worker`, on any machine sharing the store)
-- claims a queued training run or evaluation by writing its name and a lease expiry, renews
-- the lease while it works, and clears the claim when it is done. A claim whose lease has
-- expired (its worker died) may be taken by another worker, which resumes a run from its last
-- trainer state. Lease times are UTC ISO-8601 text, compared as text.
ALTER TABLE runs ADD COLUMN claimed_by TEXT;
ALTER TABLE runs ADD COLUMN lease_expires_at TEXT;
ALTER TABLE evaluations ADD COLUMN claimed_by TEXT;
ALTER TABLE evaluations ADD COLUMN lease_expires_at TEXT;
