-- Clinical records. What `bioglove import thesis` created, keyed by the 2018 system's identity of
-- it (an institution's name key, a username's key), so that a second run creates nothing twice
-- and an account made on this server is never taken for an imported one. Imported evaluations
-- need no row here: their client_uuid is derived from the thesis's key (patient, date and time).
CREATE TABLE thesis_imports (
    kind        TEXT   NOT NULL CHECK (kind IN ('institution', 'user')),
    source_key  TEXT   NOT NULL,
    target_id   BIGINT NOT NULL,
    imported_at BIGINT NOT NULL,
    PRIMARY KEY (kind, source_key)
);

-- Deep brain stimulation sessions: one surgery (patient, side), its rigidity trials the
-- evaluations uploaded with a stimulation setting (the API's `dbs` object). The improvement of
-- a trial is its evaluation's max_rigidity_improvement.
CREATE TABLE dbs_sessions (
    id             INTEGER PRIMARY KEY AUTOINCREMENT,
    client_uuid    TEXT    NOT NULL UNIQUE,
    institution_id BIGINT  NOT NULL REFERENCES institutions (id),
    patient_id     TEXT    NOT NULL,
    side           TEXT    NOT NULL CHECK (side IN ('left', 'right')),
    started_at     BIGINT  NOT NULL,
    created_at     BIGINT  NOT NULL
);
CREATE TABLE dbs_trials (
    evaluation_id   BIGINT PRIMARY KEY REFERENCES evaluations (id) ON DELETE CASCADE,
    session_id      BIGINT NOT NULL REFERENCES dbs_sessions (id),
    electrode_track TEXT   NOT NULL,
    depth_mm        DOUBLE PRECISION NOT NULL,
    contact         BIGINT NOT NULL CHECK (contact BETWEEN 0 AND 15),
    amplitude_ma    DOUBLE PRECISION NOT NULL,
    pulse_width_us  DOUBLE PRECISION NOT NULL,
    frequency_hz    DOUBLE PRECISION NOT NULL
);
CREATE INDEX dbs_trials_session ON dbs_trials (session_id);
