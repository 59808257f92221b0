//! Password hashing (argon2id), for the server, the command line and the demo, and the rules a
//! new password must meet ([`policy`]).

pub mod policy;

use argon2::password_hash::phc::PasswordHash;
use argon2::password_hash::{PasswordHasher, PasswordVerifier};
use argon2::{Algorithm, Argon2, Params, Version};
use std::sync::Arc;
use tokio::sync::Semaphore;

/// Hashes and verifies passwords off the async threads.
#[derive(Clone)]
pub struct Passwords {
    argon: Arc<Argon2<'static>>,
    // Verified when the username does not exist, so both cases take the same time.
    dummy_hash: Arc<String>,
    // Each hash holds `memory_kib` for its duration: at most this many run at once, so a flood
    // queues instead of taking the server's memory (and CPU from every other request). Sign-in
    // has slots of its own, so a flood of account creations or password changes (which queue
    // on `other`) cannot make signing in wait.
    sign_in: Arc<Semaphore>,
    other: Arc<Semaphore>,
}

impl std::fmt::Debug for Passwords {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Passwords(argon2id)")
    }
}

impl Passwords {
    /// argon2id with `memory_kib` KiB, 2 passes, 1 lane (OWASP's first recommended setting at the
    /// default memory).
    pub fn new(memory_kib: u32) -> anyhow::Result<Passwords> {
        let params = Params::new(memory_kib, 2, 1, None)
            .map_err(|e| anyhow::anyhow!("argon2 parameters: {e}"))?;
        let argon = Argon2::new(Algorithm::Argon2id, Version::V0x13, params);
        let dummy = argon
            .hash_password(b"dummy password for unknown users")
            .map_err(|e| anyhow::anyhow!("argon2: {e}"))?
            .to_string();
        let parallel = std::thread::available_parallelism().map_or(2, |n| n.get());
        Ok(Passwords {
            argon: Arc::new(argon),
            dummy_hash: Arc::new(dummy),
            sign_in: Arc::new(Semaphore::new(parallel)),
            other: Arc::new(Semaphore::new((parallel / 2).max(1))),
        })
    }

    /// Hashes a password into a PHC string (`$argon2id$v=19$…`).
    pub async fn hash(&self, password: &str) -> anyhow::Result<String> {
        let argon = self.argon.clone();
        let pw = password.to_owned();
        let _permit = self.other.acquire().await?;
        tokio::task::spawn_blocking(move || {
            argon
                .hash_password(pw.as_bytes())
                .map(|h| h.to_string())
                .map_err(|e| anyhow::anyhow!("argon2: {e}"))
        })
        .await?
    }

    /// True when `password` matches `hash`, checked on the sign-in slots. With `None` (no such
    /// user) a dummy hash is checked and the answer is false.
    pub async fn verify_sign_in(&self, password: &str, hash: Option<&str>) -> bool {
        self.verify_on(&self.sign_in, password, hash).await
    }

    /// Like [`Passwords::verify_sign_in`] on the other slots (a password change's current
    /// password).
    pub async fn verify(&self, password: &str, hash: Option<&str>) -> bool {
        self.verify_on(&self.other, password, hash).await
    }

    async fn verify_on(&self, slots: &Semaphore, password: &str, hash: Option<&str>) -> bool {
        let argon = self.argon.clone();
        let pw = password.to_owned();
        let known = hash.is_some();
        let phc = hash
            .map(str::to_owned)
            .unwrap_or_else(|| self.dummy_hash.as_ref().clone());
        let Ok(_permit) = slots.acquire().await else {
            return false;
        };
        let ok = tokio::task::spawn_blocking(move || {
            PasswordHash::new(&phc).is_ok_and(|h| argon.verify_password(pw.as_bytes(), &h).is_ok())
        })
        .await
        .unwrap_or(false);
        ok && known
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn hash_then_verify_accepts_only_the_right_password() {
        let p = Passwords::new(256).unwrap();
        let h = p.hash("correct horse battery").await.unwrap();
        assert!(h.starts_with("$argon2id$v=19$m=256,t=2,p=1$"));
        assert!(p.verify("correct horse battery", Some(&h)).await);
        assert!(p.verify_sign_in("correct horse battery", Some(&h)).await);
        assert!(!p.verify("correct horse batterx", Some(&h)).await);
        assert!(!p.verify("dummy password for unknown users", None).await);
        assert!(!p.verify("x", Some("not a phc string")).await);
    }
}
