//! The audit trail: an append-only log of security-relevant and data-changing actions.
//!
//! The product only ever inserts and reads; triggers in both schemas reject `UPDATE` and `DELETE`.

use super::{Bind, Db, Where, like_pattern, now_ms, storable};
use sqlx::FromRow;

/// What happened. Stored as its [`Action::as_str`] name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Action {
    /// Successful sign-in (target: lower-case username).
    SignIn,
    /// Failed sign-in: unknown user or wrong password (target: lower-case username as typed).
    SignInFailed,
    /// Correct password for a disabled account.
    SignInInactive,
    /// Refused because of too many failures.
    SignInThrottled,
    /// Sign-out.
    SignOut,
    /// Account created (self-registration or command line).
    AccountCreated,
    /// Account activated by an administrator.
    AccountActivated,
    /// Account deactivated by an administrator.
    AccountDeactivated,
    /// The user changed their password.
    PasswordChanged,
    /// A change of password was refused: the current password was wrong.
    PasswordChangeFailed,
    /// An administrator reset a password to a one-time one.
    PasswordReset,
    /// Institution created.
    InstitutionCreated,
    /// Institution renamed.
    InstitutionRenamed,
    /// Evaluation discarded.
    EvaluationDiscarded,
    /// Discarded evaluation made valid again.
    EvaluationRevalidated,
    /// Evaluation permanently deleted.
    EvaluationDeleted,
    /// Raw log downloaded.
    RawLogDownloaded,
    /// Evaluation uploaded through the API (a retry of a stored one is not recorded again).
    EvaluationUploaded,
    /// Raw log uploaded through the API (likewise).
    RawLogUploaded,
    /// A table exported (CSV) or a research archive built (target: which; detail: the filter).
    EvaluationsExported,
    /// An administrator cleared the throttling of an account or an address.
    ThrottleCleared,
}

impl Action {
    /// Every action, for the filter menu.
    pub const ALL: [Action; 21] = [
        Action::SignIn,
        Action::SignInFailed,
        Action::SignInInactive,
        Action::SignInThrottled,
        Action::SignOut,
        Action::AccountCreated,
        Action::AccountActivated,
        Action::AccountDeactivated,
        Action::PasswordChanged,
        Action::PasswordChangeFailed,
        Action::PasswordReset,
        Action::InstitutionCreated,
        Action::InstitutionRenamed,
        Action::EvaluationDiscarded,
        Action::EvaluationRevalidated,
        Action::EvaluationDeleted,
        Action::RawLogDownloaded,
        Action::EvaluationUploaded,
        Action::RawLogUploaded,
        Action::EvaluationsExported,
        Action::ThrottleCleared,
    ];

    /// The stored name.
    pub fn as_str(self) -> &'static str {
        match self {
            Action::SignIn => "sign_in",
            Action::SignInFailed => "sign_in_failed",
            Action::SignInInactive => "sign_in_inactive",
            Action::SignInThrottled => "sign_in_throttled",
            Action::SignOut => "sign_out",
            Action::AccountCreated => "account_created",
            Action::AccountActivated => "account_activated",
            Action::AccountDeactivated => "account_deactivated",
            Action::PasswordChanged => "password_changed",
            Action::PasswordChangeFailed => "password_change_failed",
            Action::PasswordReset => "password_reset",
            Action::InstitutionCreated => "institution_created",
            Action::InstitutionRenamed => "institution_renamed",
            Action::EvaluationDiscarded => "evaluation_discarded",
            Action::EvaluationRevalidated => "evaluation_revalidated",
            Action::EvaluationDeleted => "evaluation_deleted",
            Action::RawLogDownloaded => "raw_log_downloaded",
            Action::EvaluationUploaded => "evaluation_uploaded",
            Action::RawLogUploaded => "raw_log_uploaded",
            Action::EvaluationsExported => "evaluations_exported",
            Action::ThrottleCleared => "throttle_cleared",
        }
    }

    /// Parses a stored name.
    pub fn parse(s: &str) -> Option<Action> {
        Action::ALL.into_iter().find(|a| a.as_str() == s)
    }
}

/// Who did it and from where.
#[derive(Clone, Debug)]
pub struct Actor {
    /// The signed-in user, if any.
    pub user_id: Option<i64>,
    /// Their username, or `-` when anonymous, or `cli` for the command line.
    pub name: String,
    /// Client address (`cli` for the command line).
    pub ip: String,
}

/// Appends one entry.
pub async fn record(
    db: &Db,
    actor: &Actor,
    action: Action,
    target: &str,
    detail: &str,
) -> Result<(), sqlx::Error> {
    let _turn = db.write_turn().await;
    sqlx::query(
        "INSERT INTO audit_log (at, actor_id, actor, action, target, detail, ip, net) \
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8)",
    )
    .bind(now_ms())
    .bind(actor.user_id)
    .bind(storable(&actor.name).into_owned())
    .bind(action.as_str())
    .bind(storable(target).into_owned())
    .bind(storable(detail).into_owned())
    .bind(&actor.ip)
    .bind(network_of(&actor.ip))
    .execute(db.pool())
    .await?;
    Ok(())
}

/// One entry of the log.
#[derive(Clone, Debug, FromRow)]
pub struct Entry {
    /// Key, increasing with time.
    pub id: i64,
    /// When (UTC ms).
    pub at: i64,
    /// Who.
    pub actor: String,
    /// What (an [`Action`] name).
    pub action: String,
    /// On what.
    pub target: String,
    /// Details.
    pub detail: String,
    /// From where.
    pub ip: String,
}

/// Filter of the audit page.
#[derive(Clone, Debug, Default)]
pub struct AuditFilter {
    /// Text found in actor, target, detail or address.
    pub text: Option<String>,
    /// Only this action.
    pub action: Option<Action>,
}

/// One page of entries, newest first, and the number of all matching entries.
pub async fn list(
    db: &Db,
    f: &AuditFilter,
    limit: i64,
    offset: i64,
) -> Result<(Vec<Entry>, i64), sqlx::Error> {
    let mut w = Where::default();
    if let Some(t) = f.text.as_deref().filter(|t| !t.is_empty()) {
        w.push(
            "(lower(actor) LIKE ? ESCAPE '\\' OR lower(target) LIKE ? ESCAPE '\\' \
             OR lower(detail) LIKE ? ESCAPE '\\' OR lower(ip) LIKE ? ESCAPE '\\')",
            std::iter::repeat_n(Bind::Text(like_pattern(t)), 4),
        );
    }
    if let Some(a) = f.action {
        w.push("action = ?", [Bind::Text(a.as_str().to_owned())]);
    }
    super::fetch_page(
        db,
        "audit_log",
        "SELECT id, at, actor, action, target, detail, ip FROM audit_log",
        "ORDER BY at DESC, id DESC",
        w,
        limit,
        offset,
    )
    .await
}

/// The network an address is throttled as: an IPv6 address's /64 (one customer's allocation),
/// an IPv4 address itself (IPv4-mapped IPv6 addresses count as IPv4); other text as is.
pub fn network_of(ip: &str) -> String {
    match ip.parse::<std::net::IpAddr>() {
        Ok(std::net::IpAddr::V6(v6)) => match v6.to_ipv4_mapped() {
            Some(v4) => v4.to_string(),
            None => {
                let s = v6.segments();
                format!("{:x}:{:x}:{:x}:{:x}::/64", s[0], s[1], s[2], s[3])
            }
        },
        Ok(addr) => addr.to_string(),
        Err(_) => ip.to_owned(),
    }
}

#[cfg(test)]
mod tests {
    use super::network_of;

    #[test]
    fn ipv6_addresses_are_throttled_by_their_64() {
        assert_eq!(network_of("2001:db8:1:2::1"), "2001:db8:1:2::/64");
        assert_eq!(network_of("2001:db8:1:2:ffff:1:2:3"), "2001:db8:1:2::/64");
        assert_eq!(network_of("2001:db8::1"), "2001:db8:0:0::/64");
        assert_ne!(network_of("2001:db8:1:3::1"), network_of("2001:db8:1:2::1"));
        assert_eq!(network_of("::ffff:192.0.2.7"), "192.0.2.7");
        assert_eq!(network_of("192.0.2.7"), "192.0.2.7");
        assert_eq!(network_of("cli"), "cli");
    }
}
