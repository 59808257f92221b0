//! Raw-log storage: gzip streams cut into chunks of at most [`CHUNK_BYTES`] (table
//! `raw_log_chunks`), so a 6-hour log is never one value in memory, on either engine.
//!
//! A log is written in one transaction (its row first, then its chunks), so it is there whole or
//! not at all; a second log for the same evaluation is refused by the row's key, which makes
//! concurrent uploads of one log store it once. Rows written before compression (encoding
//! `identity`) keep their bytes in `raw_logs.content` and are still read.

use super::{Db, is_unique_violation, now_ms};
use flate2::Compression;
use flate2::write::GzEncoder;
use sha2::{Digest, Sha256};
use sqlx::Row as _;
use std::io::{Read, Write as _};

/// Largest chunk of the stored gzip stream.
pub const CHUNK_BYTES: usize = 1024 * 1024;

/// How a log's bytes are stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encoding {
    /// Uncompressed, in `raw_logs.content` (rows of before compression).
    Identity,
    /// A gzip stream in `raw_log_chunks`.
    Gzip,
}

/// What is stored of a log, without its bytes.
#[derive(Clone, Debug)]
pub struct StoredLog {
    /// The evaluation it belongs to.
    pub evaluation_id: i64,
    /// Suggested file name (`patientID ddmmyyyy hhmmss`).
    pub file_name: String,
    /// Size of the log, uncompressed.
    pub size_bytes: i64,
    /// SHA-256 of the uncompressed log, lower-case hex.
    pub sha256: String,
    /// How the bytes are stored.
    pub encoding: Encoding,
    /// Size of the stored gzip stream (gzip rows).
    pub stored_bytes: Option<i64>,
    /// SHA-256 of the stored gzip stream (gzip rows).
    pub stored_sha256: Option<String>,
    /// `bioglove-rawlog-1` or `thesis`, when known.
    pub format: Option<String>,
    /// Number of chunks (gzip rows).
    pub chunks: i64,
}

/// Size, checksum and name of a log, if the evaluation has one.
pub async fn info(db: &Db, evaluation_id: i64) -> Result<Option<StoredLog>, sqlx::Error> {
    let row = sqlx::query(
        "SELECT r.file_name, r.size_bytes, r.sha256, r.encoding, r.stored_bytes, r.stored_sha256, \
         r.format, (SELECT COUNT(*) FROM raw_log_chunks c WHERE c.evaluation_id = r.evaluation_id) AS chunks \
         FROM raw_logs r WHERE r.evaluation_id = $1",
    )
    .bind(evaluation_id)
    .fetch_optional(db.pool())
    .await?;
    row.map(|r| {
        let encoding: String = r.try_get("encoding")?;
        Ok(StoredLog {
            evaluation_id,
            file_name: r.try_get("file_name")?,
            size_bytes: r.try_get("size_bytes")?,
            sha256: r.try_get("sha256")?,
            encoding: if encoding == "gzip" {
                Encoding::Gzip
            } else {
                Encoding::Identity
            },
            stored_bytes: r.try_get("stored_bytes")?,
            stored_sha256: r.try_get("stored_sha256")?,
            format: r.try_get("format")?,
            chunks: r.try_get("chunks")?,
        })
    })
    .transpose()
}

/// Chunk `seq` (from 0) of a gzip row.
pub async fn chunk(db: &Db, evaluation_id: i64, seq: i64) -> Result<Option<Vec<u8>>, sqlx::Error> {
    let row: Option<(Vec<u8>,)> =
        sqlx::query_as("SELECT data FROM raw_log_chunks WHERE evaluation_id = $1 AND seq = $2")
            .bind(evaluation_id)
            .bind(seq)
            .fetch_optional(db.pool())
            .await?;
    Ok(row.map(|r| r.0))
}

/// The bytes of an identity row.
pub async fn identity_content(db: &Db, evaluation_id: i64) -> Result<Option<Vec<u8>>, sqlx::Error> {
    let row: Option<(Vec<u8>,)> =
        sqlx::query_as("SELECT content FROM raw_logs WHERE evaluation_id = $1")
            .bind(evaluation_id)
            .fetch_optional(db.pool())
            .await?;
    Ok(row.map(|r| r.0))
}

/// The whole log, uncompressed, in memory (small logs: the pages' 16 MiB path).
pub async fn read_all(db: &Db, evaluation_id: i64) -> anyhow::Result<Option<Vec<u8>>> {
    let Some(log) = info(db, evaluation_id).await? else {
        return Ok(None);
    };
    if log.encoding == Encoding::Identity {
        return Ok(identity_content(db, evaluation_id).await?);
    }
    let mut gz = Vec::with_capacity(log.stored_bytes.unwrap_or(0).max(0) as usize);
    for seq in 0..log.chunks {
        gz.extend(chunk(db, evaluation_id, seq).await?.unwrap_or_default());
    }
    let mut out = Vec::with_capacity(log.size_bytes.max(0) as usize);
    flate2::read::MultiGzDecoder::new(&gz[..]).read_to_end(&mut out)?;
    Ok(Some(out))
}

/// A log about to be stored: its description and a reader over its gzip stream.
pub struct NewLog {
    /// The evaluation.
    pub evaluation_id: i64,
    /// Suggested file name.
    pub file_name: String,
    /// Uncompressed size.
    pub size_bytes: i64,
    /// SHA-256 of the uncompressed log, lower-case hex.
    pub sha256: String,
    /// Size of the gzip stream.
    pub stored_bytes: i64,
    /// SHA-256 of the gzip stream, lower-case hex.
    pub stored_sha256: String,
    /// `bioglove-rawlog-1` or `thesis`.
    pub format: Option<String>,
    /// The gzip stream (a spooled temporary file for uploads).
    pub gzip: Box<dyn Read + Send>,
}

/// What [`store`] did.
#[derive(Debug)]
pub enum Stored {
    /// The log is stored now.
    New,
    /// The same log (same SHA-256) was stored already; nothing changed.
    Same(StoredLog),
    /// A different log is stored for this evaluation; nothing changed.
    Different(StoredLog),
}

/// Reads the next chunk off the blocking reader, on a blocking thread.
async fn next_chunk(
    mut reader: Box<dyn Read + Send>,
) -> std::io::Result<(Box<dyn Read + Send>, Vec<u8>)> {
    tokio::task::spawn_blocking(move || {
        let mut buf = Vec::with_capacity(CHUNK_BYTES);
        (&mut reader)
            .take(CHUNK_BYTES as u64)
            .read_to_end(&mut buf)?;
        Ok((reader, buf))
    })
    .await
    .map_err(std::io::Error::other)?
}

/// Stores a log in one transaction, unless the evaluation has one already.
pub async fn store(db: &Db, log: NewLog) -> anyhow::Result<Stored> {
    let turn = db.write_turn().await;
    let mut tx = db.pool().begin().await?;
    // The row first: it takes the evaluation's key, so a concurrent upload of a log waits here
    // (or fails on the key) instead of writing chunks of its own.
    let inserted = sqlx::query(
        "INSERT INTO raw_logs (evaluation_id, file_name, content, size_bytes, sha256, created_at, \
         encoding, stored_bytes, stored_sha256, format) VALUES ($1, $2, $3, $4, $5, $6, 'gzip', $7, $8, $9)",
    )
    .bind(log.evaluation_id)
    .bind(&log.file_name)
    .bind(Vec::<u8>::new())
    .bind(log.size_bytes)
    .bind(&log.sha256)
    .bind(now_ms())
    .bind(log.stored_bytes)
    .bind(&log.stored_sha256)
    .bind(&log.format)
    .execute(&mut *tx)
    .await;
    match inserted {
        Ok(_) => {}
        Err(e) if is_unique_violation(&e) => {
            drop(tx);
            drop(turn);
            let existing = info(db, log.evaluation_id)
                .await?
                .ok_or_else(|| anyhow::anyhow!("raw log vanished after a key conflict"))?;
            return Ok(if existing.sha256 == log.sha256 {
                Stored::Same(existing)
            } else {
                Stored::Different(existing)
            });
        }
        Err(e) => return Err(e.into()),
    }
    let mut reader = log.gzip;
    let mut seq = 0_i64;
    let mut written = 0_i64;
    loop {
        let (r, buf) = next_chunk(reader).await?;
        reader = r;
        if buf.is_empty() {
            break;
        }
        written += buf.len() as i64;
        sqlx::query("INSERT INTO raw_log_chunks (evaluation_id, seq, data) VALUES ($1, $2, $3)")
            .bind(log.evaluation_id)
            .bind(seq)
            .bind(buf)
            .execute(&mut *tx)
            .await?;
        seq += 1;
    }
    anyhow::ensure!(
        written == log.stored_bytes,
        "the spooled raw log has {written} bytes, expected {}",
        log.stored_bytes
    );
    tx.commit().await?;
    Ok(Stored::New)
}

/// Stores a small log given whole (the demo and test path of `evaluations::insert`), compressed,
/// inside the caller's transaction.
pub async fn insert_bytes(
    conn: &mut sqlx::AnyConnection,
    evaluation_id: i64,
    file_name: &str,
    bytes: &[u8],
) -> Result<(), sqlx::Error> {
    insert_bytes_as(conn, evaluation_id, file_name, bytes, None).await
}

/// Like [`insert_bytes`], naming the log's format (`bioglove-rawlog-1`, `thesis`) when known.
pub async fn insert_bytes_as(
    conn: &mut sqlx::AnyConnection,
    evaluation_id: i64,
    file_name: &str,
    bytes: &[u8],
    format: Option<&str>,
) -> Result<(), sqlx::Error> {
    let mut enc = GzEncoder::new(Vec::new(), Compression::fast());
    // Writing to a Vec cannot fail.
    enc.write_all(bytes).expect("gzip into memory");
    let gz = enc.finish().expect("gzip into memory");
    sqlx::query(
        "INSERT INTO raw_logs (evaluation_id, file_name, content, size_bytes, sha256, created_at, \
         encoding, stored_bytes, stored_sha256, format) VALUES ($1, $2, $3, $4, $5, $6, 'gzip', $7, $8, $9)",
    )
    .bind(evaluation_id)
    .bind(file_name)
    .bind(Vec::<u8>::new())
    .bind(bytes.len() as i64)
    .bind(super::evaluations::sha256_hex(bytes))
    .bind(now_ms())
    .bind(gz.len() as i64)
    .bind(hex(&Sha256::digest(&gz)))
    .bind(format.map(str::to_owned))
    .execute(&mut *conn)
    .await?;
    for (seq, data) in gz.chunks(CHUNK_BYTES).enumerate() {
        sqlx::query("INSERT INTO raw_log_chunks (evaluation_id, seq, data) VALUES ($1, $2, $3)")
            .bind(evaluation_id)
            .bind(seq as i64)
            .bind(data.to_vec())
            .execute(&mut *conn)
            .await?;
    }
    Ok(())
}

/// Lower-case hex.
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}
