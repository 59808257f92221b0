-- The REST API (/api/v1). Who uploaded an evaluation and when are its user_id and created_at.

-- Fields of an upload that older rows (demo seeding, pages) do not have: NULL there.
ALTER TABLE evaluations ADD COLUMN sensor_position TEXT CHECK (sensor_position IN ('top', 'palm'));
ALTER TABLE evaluations ADD COLUMN notes TEXT;
ALTER TABLE evaluations ADD COLUMN algorithm TEXT;
ALTER TABLE evaluations ADD COLUMN client_version TEXT;
-- date_time exactly as uploaded (RFC 3339 with the clinician's offset); recorded_at is its instant.
ALTER TABLE evaluations ADD COLUMN date_time TEXT;

-- Bearer tokens of the API. Only the SHA-256 of a token is kept; a token works while the account
-- is active and its auth_epoch is the one the token was issued in (like a session).
CREATE TABLE api_tokens (
    id           INTEGER PRIMARY KEY AUTOINCREMENT,
    user_id      BIGINT  NOT NULL REFERENCES users (id),
    token_hash   TEXT    NOT NULL UNIQUE,
    auth_epoch   BIGINT  NOT NULL,
    created_at   BIGINT  NOT NULL,
    expires_at   BIGINT  NOT NULL,
    last_used_at BIGINT  NOT NULL,
    user_agent   TEXT    NOT NULL,
    ip           TEXT    NOT NULL
);
CREATE INDEX api_tokens_user ON api_tokens (user_id);
CREATE INDEX api_tokens_expiry ON api_tokens (expires_at);

-- A user's target per movement (degrees); no row means the SPEC §4 defaults.
CREATE TABLE user_preferences (
    user_id                 BIGINT PRIMARY KEY REFERENCES users (id),
    target_flexion          DOUBLE PRECISION NOT NULL,
    target_extension        DOUBLE PRECISION NOT NULL,
    target_pronation        DOUBLE PRECISION NOT NULL,
    target_supination       DOUBLE PRECISION NOT NULL,
    target_radial_deviation DOUBLE PRECISION NOT NULL,
    target_ulnar_deviation  DOUBLE PRECISION NOT NULL,
    updated_at              BIGINT NOT NULL
);

-- Raw logs are stored gzip-compressed in chunks of at most 1 MiB (raw_log_chunks, in seq order),
-- so a 6-hour log is never one value in memory. Rows of before keep their bytes in content
-- (encoding 'identity'); a gzip row has an empty content. size_bytes and sha256 stay those of the
-- uncompressed log; stored_bytes and stored_sha256 are those of the gzip stream.
ALTER TABLE raw_logs ADD COLUMN encoding TEXT NOT NULL DEFAULT 'identity' CHECK (encoding IN ('identity', 'gzip'));
ALTER TABLE raw_logs ADD COLUMN stored_bytes BIGINT;
ALTER TABLE raw_logs ADD COLUMN stored_sha256 TEXT;
-- 'bioglove-rawlog-1' or 'thesis' (the thesis app's line format); NULL for rows of before.
ALTER TABLE raw_logs ADD COLUMN format TEXT;
CREATE TABLE raw_log_chunks (
    evaluation_id BIGINT NOT NULL REFERENCES raw_logs (evaluation_id) ON DELETE CASCADE,
    seq           BIGINT NOT NULL,
    data          BLOB   NOT NULL,
    PRIMARY KEY (evaluation_id, seq)
);
