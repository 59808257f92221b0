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
