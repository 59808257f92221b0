-- Throttling of password guesses and account creation, kept in the database so that every app
-- server on it counts the same attempts (the locks used to be per process, so a burst split
-- across servers got extra guesses). One row per throttled subject:
--   kind 'net'      a client network (see db::audit::network_of): its failed guesses
--   kind 'pair'     an account from a network: its failed guesses; next_at is when this pair
--                   may try again while the account is under back-off
--   kind 'account'  an account from anywhere: its guesses, which set the back-off
--   kind 'register' a client network's account creations
-- hits count within the window that began at window_start (UTC ms); account and net repeat
-- the parts of the subject so that an administrator can list and clear them.
CREATE TABLE auth_throttle (
    kind         TEXT   NOT NULL,
    subject      TEXT   NOT NULL,
    account      TEXT   NOT NULL,
    net          TEXT   NOT NULL,
    hits         BIGINT NOT NULL,
    window_start BIGINT NOT NULL,
    next_at      BIGINT,
    updated_at   BIGINT NOT NULL,
    PRIMARY KEY (kind, subject)
);
CREATE INDEX auth_throttle_account ON auth_throttle (account);
CREATE INDEX auth_throttle_updated ON auth_throttle (updated_at);

-- Keys the app servers on this database share (created on first start): the key that signs the
-- CSRF cookie of anonymous forms, so that any server accepts the cookie another one set.
CREATE TABLE app_secrets (
    name  TEXT PRIMARY KEY,
    value TEXT NOT NULL
);
