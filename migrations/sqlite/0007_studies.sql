-- A study: a matrix of training runs (algorithm x scenario x config variant x seed) and
-- the tests run on every resulting policy. Its runs are ordinary runs; a cell links one
-- run and, once it is tested, the evaluation of its policy. `spec_json` is the validated
-- request, kept to show and to re-create the study.
CREATE TABLE studies (
    id              INTEGER PRIMARY KEY AUTOINCREMENT,
    name            TEXT    NOT NULL,
    spec_json       TEXT    NOT NULL,
    status          TEXT    NOT NULL CHECK (status IN ('running', 'completed', 'cancelled')),
    created_at      TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    finished_at     TEXT
);

-- `variant` is '' for the study's base config, else the label of the values a sweep set
-- (`td3.actor_lr=0.0003`); `variant_json` holds those values as a JSON object.
CREATE TABLE study_cells (
    study_id        INTEGER NOT NULL REFERENCES studies (id) ON DELETE CASCADE,
    cell_idx        INTEGER NOT NULL,
    variant         TEXT    NOT NULL,
    variant_json    TEXT    NOT NULL,
    run_id          INTEGER REFERENCES runs (id) ON DELETE SET NULL,
    evaluation_id   INTEGER REFERENCES evaluations (id) ON DELETE SET NULL,
    PRIMARY KEY (study_id, cell_idx)
);
CREATE INDEX study_cells_by_run ON study_cells (run_id);

-- When an evaluation's job started (it may wait for a job slot after it is queued): a
-- study's time split needs the test's own time. NULL for evaluations made before.
ALTER TABLE evaluations ADD COLUMN started_at TEXT;
