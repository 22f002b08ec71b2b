-- A run's free-text notes, editable after creation (PATCH /api/runs/{id}); '' when none.
ALTER TABLE runs ADD COLUMN notes TEXT NOT NULL DEFAULT '';
