-- Landing Lab run storage. Timestamps are UTC ISO-8601 text.

CREATE TABLE runs (
    id              INTEGER PRIMARY KEY AUTOINCREMENT,
    name            TEXT    NOT NULL,
    algo            TEXT    NOT NULL,
    scenario        TEXT    NOT NULL,
    seed            INTEGER NOT NULL,
    -- The full, validated training configuration as JSON.
    config_json     TEXT    NOT NULL,
    status          TEXT    NOT NULL CHECK (status IN
                        ('queued', 'running', 'completed', 'failed', 'cancelled', 'interrupted')),
    episodes_total  INTEGER NOT NULL CHECK (episodes_total > 0),
    episodes_done   INTEGER NOT NULL DEFAULT 0,
    accepts_web_advice INTEGER NOT NULL DEFAULT 0,
    error           TEXT,
    created_at      TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    started_at      TEXT,
    finished_at     TEXT,
    updated_at      TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);
CREATE INDEX runs_by_status ON runs (status);

CREATE TABLE run_tags (
    run_id  INTEGER NOT NULL REFERENCES runs (id) ON DELETE CASCADE,
    tag     TEXT    NOT NULL,
    PRIMARY KEY (run_id, tag)
);
CREATE INDEX run_tags_by_tag ON run_tags (tag);

-- One row per finished training episode; written in the same transaction as
-- runs.episodes_done, so an acknowledged episode is never lost.
CREATE TABLE episodes (
    run_id          INTEGER NOT NULL REFERENCES runs (id) ON DELETE CASCADE,
    episode_idx     INTEGER NOT NULL,
    episode_return  REAL    NOT NULL,
    success         INTEGER NOT NULL,
    metrics_json    TEXT    NOT NULL,
    PRIMARY KEY (run_id, episode_idx)
);

-- kind 'policy': the actor's burn record (what the browser loads);
-- kind 'trainer_state': everything needed to resume training.
CREATE TABLE checkpoints (
    id              INTEGER PRIMARY KEY AUTOINCREMENT,
    run_id          INTEGER NOT NULL REFERENCES runs (id) ON DELETE CASCADE,
    episode_idx     INTEGER NOT NULL,
    kind            TEXT    NOT NULL CHECK (kind IN ('policy', 'trainer_state')),
    bytes           BLOB    NOT NULL,
    created_at      TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);
CREATE INDEX checkpoints_by_run ON checkpoints (run_id, kind, episode_idx);

CREATE TABLE evaluations (
    id              INTEGER PRIMARY KEY AUTOINCREMENT,
    run_id          INTEGER REFERENCES runs (id) ON DELETE CASCADE,
    checkpoint_id   INTEGER REFERENCES checkpoints (id) ON DELETE SET NULL,
    status          TEXT    NOT NULL CHECK (status IN ('queued', 'running', 'completed', 'failed', 'cancelled', 'interrupted')),
    settings_json   TEXT    NOT NULL,
    report_json     TEXT,
    error           TEXT,
    created_at      TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    finished_at     TEXT
);
CREATE INDEX evaluations_by_run ON evaluations (run_id);

-- Advised episodes sent by web users for a run (ACOACH).
CREATE TABLE advice (
    id              INTEGER PRIMARY KEY AUTOINCREMENT,
    run_id          INTEGER NOT NULL REFERENCES runs (id) ON DELETE CASCADE,
    recording_id    TEXT    REFERENCES recordings (id) ON DELETE SET NULL,
    advised_steps   INTEGER NOT NULL,
    accepted        INTEGER NOT NULL,
    reason          TEXT,
    created_at      TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);
CREATE INDEX advice_by_run ON advice (run_id);

-- Recorded episodes for replay: enough to re-simulate bit-identically.
CREATE TABLE recordings (
    id              TEXT    PRIMARY KEY,
    run_id          INTEGER REFERENCES runs (id) ON DELETE CASCADE,
    kind            TEXT    NOT NULL CHECK (kind IN ('training', 'evaluation', 'live', 'advised')),
    seed            INTEGER NOT NULL,
    sim_config_json TEXT    NOT NULL,
    policy_checkpoint_id INTEGER REFERENCES checkpoints (id) ON DELETE SET NULL,
    actions_json    TEXT    NOT NULL,
    final_state_hash TEXT   NOT NULL,
    outcome         TEXT,
    created_at      TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);
CREATE INDEX recordings_by_run ON recordings (run_id);
