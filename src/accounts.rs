//! The `institution` and `user` commands: institutions and accounts made on the command line
//! (the first administrator in particular), recorded in the audit trail like the pages' changes.

use crate::db::audit::{self, Action, Actor};
use crate::db::{Db, institutions, users};
use crate::password::Passwords;
use crate::web::forms;
use anyhow::{Context as _, bail};
use std::io::{BufRead as _, IsTerminal as _};

/// Who the audit trail names for changes made on the command line.
fn cli_actor() -> Actor {
    Actor {
        user_id: None,
        name: "cli".into(),
        ip: "cli".into(),
    }
}

/// `institution create NAME`.
pub async fn create_institution(database_url: &str, name: &str) -> anyhow::Result<()> {
    let name = forms::name(name, "institution name").map_err(anyhow::Error::msg)?;
    let db = Db::connect(database_url).await?;
    let id = institutions::create(&db, &name).await?;
    audit::record(
        &db,
        &cli_actor(),
        Action::InstitutionCreated,
        &name,
        &format!("institution #{id}"),
    )
    .await?;
    println!("Institution {name:?} created (id {id}).");
    Ok(())
}

/// `institution list`.
pub async fn list_institutions(database_url: &str) -> anyhow::Result<()> {
    let db = Db::connect(database_url).await?;
    for i in institutions::list(&db).await? {
        println!("{}\t{}\t{} users", i.id, i.name, i.user_count);
    }
    Ok(())
}

/// A new active account, its names checked.
#[derive(Debug)]
pub struct NewAccount {
    username: String,
    institution: Option<String>,
    first_name: String,
    last_name: String,
    admin: bool,
}

impl NewAccount {
    /// Checks the names; empty given and family names are allowed here (unlike on the pages),
    /// an institution is required for clinicians.
    pub fn new(
        username: &str,
        institution: Option<String>,
        first_name: &str,
        last_name: &str,
        admin: bool,
    ) -> anyhow::Result<NewAccount> {
        let username = forms::username(username).map_err(anyhow::Error::msg)?;
        let optional_name = |raw: &str, field| {
            if raw.trim().is_empty() {
                Ok(String::new())
            } else {
                forms::name(raw, field).map_err(anyhow::Error::msg)
            }
        };
        let first_name = optional_name(first_name, "first name")?;
        let last_name = optional_name(last_name, "last name")?;
        if institution.is_none() && !admin {
            bail!("a clinician needs --institution NAME (only administrators may have none)");
        }
        Ok(NewAccount {
            username,
            institution,
            first_name,
            last_name,
            admin,
        })
    }

    /// `user create`: stores the account with `password` (already checked).
    pub async fn create(&self, database_url: &str, password: &str) -> anyhow::Result<()> {
        let db = Db::connect(database_url).await?;
        let inst = match &self.institution {
            Some(name) => Some(institutions::find_by_name(&db, name).await?.with_context(|| {
                format!("no institution named {name:?}: create it with `bioglove institution create`")
            })?),
            None => None,
        };
        let hash = Passwords::new(argon2::Params::DEFAULT_M_COST)?
            .hash(password)
            .await?;
        let new = users::NewUser {
            username: &self.username,
            password_hash: &hash,
            first_name: &self.first_name,
            last_name: &self.last_name,
            institution_id: inst,
            is_admin: self.admin,
            is_active: true,
        };
        let id = users::create(&db, &new).await?;
        let role = if self.admin {
            "administrator"
        } else {
            "clinician"
        };
        audit::record(
            &db,
            &cli_actor(),
            Action::AccountCreated,
            &users::username_key(&self.username),
            &format!("user #{id}, {role}, created on the command line"),
        )
        .await?;
        println!(
            "Active {role} account {:?} created (id {id}).",
            self.username
        );
        Ok(())
    }
}

impl NewAccount {
    /// Whose password it is, for the password rules.
    pub fn owner(&self) -> crate::password::policy::Owner<'_> {
        crate::password::policy::Owner {
            username: &self.username,
            first_name: &self.first_name,
            last_name: &self.last_name,
        }
    }
}

/// The new password for `owner`: asked twice on a terminal, else the first line of standard
/// input.
pub fn read_password(owner: crate::password::policy::Owner<'_>) -> anyhow::Result<String> {
    if std::io::stdin().is_terminal() {
        let a = rpassword::prompt_password("Password: ")?;
        let b = rpassword::prompt_password("Repeat password: ")?;
        forms::new_password(&a, &b, owner).map_err(anyhow::Error::msg)?;
        Ok(a)
    } else {
        let mut line = String::new();
        std::io::stdin().lock().read_line(&mut line)?;
        let pw = line.trim_end_matches(['\n', '\r']).to_owned();
        forms::new_password(&pw, &pw, owner).map_err(anyhow::Error::msg)?;
        Ok(pw)
    }
}
