//! Receiving a raw log: the request body streams through a blocking thread that undoes the
//! gzip content coding (if any), checks the format line by line, counts and hashes, and spools
//! the gzip stream to keep into a temporary file (in memory while small). Nothing is stored
//! until everything has passed: the caller then copies the spool into the database.
//!
//! A gzip upload of one plain member is kept as sent; anything else (identity, several
//! members, a header with a file name or comment) is compressed anew.

use super::log_format::{FormatError, LogChecker, LogFormat};
use axum::body::Body;
use bytes::Bytes;
use flate2::Compression;
use flate2::bufread::GzDecoder;
use flate2::write::GzEncoder;
use http_body_util::BodyExt as _;
use sha2::{Digest, Sha256, Sha512};
use std::io::{self, BufRead, BufReader, Read, Seek, SeekFrom, Write};
use tempfile::SpooledTempFile;

/// Spools up to this size stay in memory; larger ones go to a temporary file (unlinked, so a
/// killed server leaves nothing behind).
const SPOOL_IN_MEMORY: usize = 8 * 1024 * 1024;
/// Read size of the pipeline.
const READ_BYTES: usize = 64 * 1024;

/// The digest a client sent in `Content-Digest` (RFC 9530), over the body as sent.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ExpectedDigest {
    /// `sha-256`.
    Sha256(Vec<u8>),
    /// `sha-512`.
    Sha512(Vec<u8>),
}

/// Parses `Content-Digest`: a dictionary like `sha-256=:BASE64:, sha-512=:BASE64:`. Unknown
/// algorithms are ignored (RFC 9530 §2); at least one we can check must be there.
pub fn parse_content_digest(value: &str) -> Result<Vec<ExpectedDigest>, String> {
    use base64::Engine as _;
    let mut out = Vec::new();
    for member in value.split(',') {
        let member = member.trim();
        if member.is_empty() {
            continue;
        }
        let (alg, v) = member
            .split_once('=')
            .ok_or_else(|| format!("Content-Digest member {member:?} is not alg=:base64:"))?;
        let bytes = v
            .strip_prefix(':')
            .and_then(|v| v.strip_suffix(':'))
            .and_then(|b| base64::engine::general_purpose::STANDARD.decode(b).ok())
            .ok_or_else(|| format!("Content-Digest {alg} is not a :base64: byte sequence"))?;
        match alg.trim().to_ascii_lowercase().as_str() {
            "sha-256" if bytes.len() == 32 => out.push(ExpectedDigest::Sha256(bytes)),
            "sha-512" if bytes.len() == 64 => out.push(ExpectedDigest::Sha512(bytes)),
            "sha-256" | "sha-512" => {
                return Err(format!("Content-Digest {alg} has the wrong length"));
            }
            _ => {}
        }
    }
    if out.is_empty() {
        return Err("Content-Digest carries no sha-256 or sha-512 digest".into());
    }
    Ok(out)
}

/// What the upload must be.
#[derive(Clone, Debug)]
pub struct Expect {
    /// The body is gzip (`Content-Encoding: gzip`).
    pub gzip: bool,
    /// Digests to verify over the body as sent.
    pub digests: Vec<ExpectedDigest>,
    /// Largest body and largest log, bytes.
    pub max_bytes: u64,
}

/// A log that passed, spooled and ready to store.
pub struct Received {
    /// The gzip stream to store, positioned at its start.
    pub spool: SpooledTempFile,
    /// Its size.
    pub stored_bytes: u64,
    /// Its SHA-256, hex.
    pub stored_sha256: String,
    /// The log's size, uncompressed.
    pub size_bytes: u64,
    /// The log's SHA-256, hex.
    pub sha256: String,
    /// Its format.
    pub format: LogFormat,
}

/// Why an upload was refused.
#[derive(Debug, thiserror::Error)]
pub enum ReceiveError {
    /// Larger than the limit (as sent, or once decompressed).
    #[error("the raw log is larger than {0} bytes")]
    TooLarge(u64),
    /// The gzip stream is truncated or damaged.
    #[error("the gzip body is truncated or damaged: {0}")]
    Gzip(String),
    /// Not a log the server takes.
    #[error("{0}")]
    Format(FormatError),
    /// `Content-Digest` does not match what arrived.
    #[error("the body does not match its Content-Digest ({0})")]
    DigestMismatch(&'static str),
    /// The body stopped arriving (client gone).
    #[error("the upload was interrupted: {0}")]
    Interrupted(String),
    /// The server failed.
    #[error("{0}")]
    Internal(String),
}

/// Reads the request body that the async side passes over a channel.
struct ChannelReader {
    rx: tokio::sync::mpsc::Receiver<Bytes>,
    current: Bytes,
}

impl Read for ChannelReader {
    fn read(&mut self, out: &mut [u8]) -> io::Result<usize> {
        while self.current.is_empty() {
            match self.rx.blocking_recv() {
                Some(b) => self.current = b,
                // The sender ends the stream at the body's end, or drops early on a failure
                // that it reports itself.
                None => return Ok(0),
            }
        }
        let n = out.len().min(self.current.len());
        out[..n].copy_from_slice(&self.current.split_to(n));
        Ok(n)
    }
}

/// Hashes what is read through it.
struct Hashing<R> {
    inner: R,
    sha256: Sha256,
    sha512: Option<Sha512>,
    count: u64,
}

impl<R: Read> Read for Hashing<R> {
    fn read(&mut self, out: &mut [u8]) -> io::Result<usize> {
        let n = self.inner.read(out)?;
        self.sha256.update(&out[..n]);
        if let Some(h) = &mut self.sha512 {
            h.update(&out[..n]);
        }
        self.count += n as u64;
        Ok(n)
    }
}

/// Copies what is read through it into the spool.
struct Tee<'a, R> {
    inner: R,
    copy: &'a mut SpooledTempFile,
}

impl<R: Read> Read for Tee<'_, R> {
    fn read(&mut self, out: &mut [u8]) -> io::Result<usize> {
        let n = self.inner.read(out)?;
        self.copy.write_all(&out[..n])?;
        Ok(n)
    }
}

/// Counts and hashes what is written through it.
struct CountingWriter<W> {
    inner: W,
    sha256: Sha256,
    count: u64,
}

impl<W: Write> Write for CountingWriter<W> {
    fn write(&mut self, data: &[u8]) -> io::Result<usize> {
        let n = self.inner.write(data)?;
        self.sha256.update(&data[..n]);
        self.count += n as u64;
        Ok(n)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }
}

/// The uncompressed log: size cap, hash, format check.
struct Log {
    checker: LogChecker,
    sha256: Sha256,
    size: u64,
    max: u64,
}

impl Log {
    fn take(&mut self, bytes: &[u8]) -> Result<(), ReceiveError> {
        self.size += bytes.len() as u64;
        if self.size > self.max {
            return Err(ReceiveError::TooLarge(self.max));
        }
        self.sha256.update(bytes);
        self.checker.push(bytes).map_err(ReceiveError::Format)
    }
}

fn hex(d: &[u8]) -> String {
    crate::db::raw_logs::hex(d)
}

fn internal(e: io::Error) -> ReceiveError {
    ReceiveError::Internal(e.to_string())
}

/// Reads all of `src` into `log`; a read error is a gzip fault when `gzip` (the decoder), else
/// the body's.
fn pump(
    src: &mut impl Read,
    log: &mut Log,
    mut also: impl FnMut(&[u8]) -> io::Result<()>,
    gzip: bool,
) -> Result<(), ReceiveError> {
    let mut buf = vec![0u8; READ_BYTES];
    // A damaged gzip stream can decode to garbage before its checksum says so: a format error
    // in gzip content waits for the end of the stream, so that damage is called damage.
    let mut bad_format = None;
    loop {
        let n = match src.read(&mut buf) {
            Ok(0) => return bad_format.map_or(Ok(()), Err),
            Ok(n) => n,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
            Err(e) if gzip => return Err(ReceiveError::Gzip(e.to_string())),
            Err(e) => return Err(ReceiveError::Interrupted(e.to_string())),
        };
        if bad_format.is_some() {
            log.size += n as u64;
            if log.size > log.max {
                return Err(ReceiveError::TooLarge(log.max));
            }
            continue;
        }
        match log.take(&buf[..n]) {
            Err(e @ ReceiveError::Format(_)) if gzip => bad_format = Some(e),
            r => r?,
        }
        also(&buf[..n]).map_err(internal)?;
    }
}

/// Compresses `log_bytes` (a reader over the uncompressed log) into a new spool.
fn compress_into_spool(
    mut src: impl Read,
    log: Option<&mut Log>,
) -> Result<(SpooledTempFile, u64, String), ReceiveError> {
    let spool = tempfile::spooled_tempfile(SPOOL_IN_MEMORY);
    let writer = CountingWriter {
        inner: spool,
        sha256: Sha256::new(),
        count: 0,
    };
    let mut enc = GzEncoder::new(writer, Compression::fast());
    match log {
        Some(log) => pump(&mut src, log, |b| enc.write_all(b), false)?,
        None => {
            io::copy(&mut src, &mut enc).map_err(internal)?;
        }
    }
    let w = enc.finish().map_err(internal)?;
    Ok((w.inner, w.count, hex(&w.sha256.finalize())))
}

/// The blocking half: everything from the body's bytes to the spool.
fn process(body: ChannelReader, expect: &Expect) -> Result<Received, ReceiveError> {
    let mut sent = Hashing {
        inner: body,
        sha256: Sha256::new(),
        sha512: expect
            .digests
            .iter()
            .any(|d| matches!(d, ExpectedDigest::Sha512(_)))
            .then(Sha512::new),
        count: 0,
    };
    let mut log = Log {
        checker: LogChecker::new(),
        sha256: Sha256::new(),
        size: 0,
        max: expect.max_bytes,
    };
    let (mut spool, stored_bytes, stored_sha256) = if expect.gzip {
        let mut as_sent = tempfile::spooled_tempfile(SPOOL_IN_MEMORY);
        let mut members = 0;
        let mut plain_header = true;
        {
            let mut reader = BufReader::with_capacity(
                READ_BYTES,
                Tee {
                    inner: &mut sent,
                    copy: &mut as_sent,
                },
            );
            loop {
                let mut member = GzDecoder::new(reader);
                pump(&mut member, &mut log, |_| Ok(()), true)?;
                if let Some(h) = member.header() {
                    plain_header &=
                        h.filename().is_none() && h.comment().is_none() && h.extra().is_none();
                }
                members += 1;
                reader = member.into_inner();
                if reader.fill_buf().map_err(internal)?.is_empty() {
                    break;
                }
            }
        }
        if members == 1 && plain_header {
            as_sent.seek(SeekFrom::Start(0)).map_err(internal)?;
            let sha = hex(&sent.sha256.clone().finalize());
            (as_sent, sent.count, sha)
        } else {
            // Keep one plain member, which every gzip reader understands.
            as_sent.seek(SeekFrom::Start(0)).map_err(internal)?;
            let decoded = flate2::read::MultiGzDecoder::new(BufReader::new(as_sent));
            compress_into_spool(decoded, None)?
        }
    } else {
        compress_into_spool(&mut sent, Some(&mut log))?
    };
    let format = log.checker.finish().map_err(ReceiveError::Format)?;
    for d in &expect.digests {
        match d {
            ExpectedDigest::Sha256(want) => {
                if sent.sha256.clone().finalize().as_slice() != want.as_slice() {
                    return Err(ReceiveError::DigestMismatch("sha-256"));
                }
            }
            ExpectedDigest::Sha512(want) => {
                let got = sent.sha512.clone().map(|h| h.finalize().to_vec());
                if got.as_deref() != Some(want.as_slice()) {
                    return Err(ReceiveError::DigestMismatch("sha-512"));
                }
            }
        }
    }
    spool.seek(SeekFrom::Start(0)).map_err(internal)?;
    Ok(Received {
        spool,
        stored_bytes,
        stored_sha256,
        size_bytes: log.size,
        sha256: hex(&log.sha256.finalize()),
        format,
    })
}

/// Receives the body: the async side forwards its bytes (counting them against the limit),
/// the blocking side does the rest. The first failure of either side is the answer.
pub async fn receive(body: &mut Body, expect: Expect) -> Result<Received, ReceiveError> {
    let (tx, rx) = tokio::sync::mpsc::channel::<Bytes>(8);
    let max = expect.max_bytes;
    let worker = tokio::task::spawn_blocking(move || {
        process(
            ChannelReader {
                rx,
                current: Bytes::new(),
            },
            &expect,
        )
    });
    let forward = async move {
        let mut sent = 0_u64;
        while let Some(frame) = body.frame().await {
            let frame = frame.map_err(|e| ReceiveError::Interrupted(e.to_string()))?;
            let Ok(data) = frame.into_data() else {
                continue; // trailers
            };
            sent += data.len() as u64;
            if sent > max {
                return Err(ReceiveError::TooLarge(max));
            }
            if tx.send(data).await.is_err() {
                // The worker stopped: its result says why.
                return Ok(());
            }
        }
        Ok(())
    };
    let forwarded = forward.await;
    // The worker sees the end of the body when `tx` is gone (dropped with `forward`).
    let worked = worker
        .await
        .map_err(|e| ReceiveError::Internal(e.to_string()))?;
    match (forwarded, worked) {
        (Err(e), _) => Err(e),
        (Ok(()), r) => r,
    }
}

/// A refused upload is read on and thrown away up to this much past the limit, for at most
/// `DRAIN_SECONDS`: an HTTP/1.1 client that is still sending when the answer comes sees a reset
/// connection, not the answer, if the server closes with unread bytes. Past that the connection
/// is closed anyway (a client that sends `Expect: 100-continue` never sends a refused body).
const DRAIN_PAST_LIMIT: u64 = 16 * 1024 * 1024;
const DRAIN_SECONDS: u64 = 30;

/// Reads the rest of a body that will not be used, within the bounds above. Whether the body
/// ended is of no consequence to the caller: its answer is the refusal either way.
pub async fn drain(body: &mut Body, max_bytes: u64) {
    let budget = max_bytes.saturating_add(DRAIN_PAST_LIMIT);
    if axum::body::HttpBody::size_hint(body).lower() > budget {
        return; // declared far too large: not worth reading
    }
    let read_on = async {
        let mut read = 0_u64;
        while let Some(Ok(frame)) = body.frame().await {
            if let Some(data) = frame.data_ref() {
                read += data.len() as u64;
                if read > budget {
                    return;
                }
            }
        }
    };
    let _ended = tokio::time::timeout(std::time::Duration::from_secs(DRAIN_SECONDS), read_on).await;
}

#[cfg(test)]
mod tests {
    use super::*;

    const LOG: &[u8] = b"bioglove-rawlog 1\n@patient_id=P-1\n\
        0.045000 *0.0100;-0.0200;0.9800;1.50;0.00;-2.25;210.50;-35.00;410.25#12.1000;-3.4000;95.0000#\n";

    fn gzip(b: &[u8]) -> Vec<u8> {
        let mut e = GzEncoder::new(Vec::new(), Compression::default());
        e.write_all(b).unwrap();
        e.finish().unwrap()
    }

    fn sha256_b64(b: &[u8]) -> String {
        use base64::Engine as _;
        base64::engine::general_purpose::STANDARD.encode(Sha256::digest(b))
    }

    async fn run(
        body: Vec<u8>,
        gzip: bool,
        digest: Option<String>,
    ) -> Result<Received, ReceiveError> {
        let digests = digest
            .map(|d| parse_content_digest(&d).unwrap())
            .unwrap_or_default();
        receive(
            &mut Body::from(body),
            Expect {
                gzip,
                digests,
                max_bytes: 10_000,
            },
        )
        .await
    }

    fn stored(mut r: Received) -> Vec<u8> {
        let mut gz = Vec::new();
        r.spool.read_to_end(&mut gz).unwrap();
        assert_eq!(gz.len() as u64, r.stored_bytes);
        assert_eq!(hex(&Sha256::digest(&gz)), r.stored_sha256);
        let mut out = Vec::new();
        flate2::read::GzDecoder::new(&gz[..])
            .read_to_end(&mut out)
            .unwrap();
        assert_eq!(hex(&Sha256::digest(&out)), r.sha256);
        out
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn identity_and_gzip_bodies_store_the_same_log() {
        let r = run(
            LOG.to_vec(),
            false,
            Some(format!("sha-256=:{}:", sha256_b64(LOG))),
        )
        .await
        .unwrap();
        assert_eq!(r.format, LogFormat::BiogloveV1);
        assert_eq!(stored(r), LOG);
        let gz = gzip(LOG);
        let r = run(
            gz.clone(),
            true,
            Some(format!("sha-256=:{}:", sha256_b64(&gz))),
        )
        .await
        .unwrap();
        assert_eq!(r.stored_sha256, hex(&Sha256::digest(&gz)), "kept as sent");
        assert_eq!(stored(r), LOG);
        // Two members: stored as one.
        let mut two = gzip(&LOG[..40]);
        two.extend(gzip(&LOG[40..]));
        let r = run(two.clone(), true, None).await.unwrap();
        assert_ne!(r.stored_sha256, hex(&Sha256::digest(&two)));
        assert_eq!(stored(r), LOG);
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn bad_bodies_are_refused() {
        let gz = gzip(LOG);
        let truncated = gz[..gz.len() - 4].to_vec();
        assert!(matches!(
            run(truncated, true, None).await,
            Err(ReceiveError::Gzip(_))
        ));
        let mut corrupt = gz.clone();
        corrupt[20] ^= 0xff;
        assert!(matches!(
            run(corrupt, true, None).await,
            Err(ReceiveError::Gzip(_))
        ));
        let mut trailing = gz.clone();
        trailing.extend_from_slice(b"garbage");
        assert!(matches!(
            run(trailing, true, None).await,
            Err(ReceiveError::Gzip(_))
        ));
        assert!(matches!(
            run(LOG.to_vec(), true, None).await,
            Err(ReceiveError::Gzip(_))
        ));
        assert!(matches!(
            run(b"not a log\n".to_vec(), false, None).await,
            Err(ReceiveError::Format(FormatError::Unknown))
        ));
        let wrong = format!("sha-256=:{}:", sha256_b64(b"other"));
        assert!(matches!(
            run(LOG.to_vec(), false, Some(wrong)).await,
            Err(ReceiveError::DigestMismatch("sha-256"))
        ));
        let mut big = LOG.to_vec();
        for _ in 0..200 {
            big.extend_from_slice(&LOG[34..]);
        }
        assert!(matches!(
            run(big.clone(), false, None).await,
            Err(ReceiveError::TooLarge(_))
        ));
        // Small as sent, too large once decompressed.
        assert!(matches!(
            run(gzip(&big), true, None).await,
            Err(ReceiveError::TooLarge(_))
        ));
    }

    #[test]
    fn content_digest_is_parsed() {
        let d = parse_content_digest(
            "sha-512=:AAAA:, sha-256=:X48E9qOokqqrvdts8nOJRJN3OWDUoyWxBf7kbu9DBPE=:, md5=:x:",
        );
        assert!(d.is_err(), "a sha-512 of 3 bytes");
        let d = parse_content_digest(
            "unixsum=:AAAA:, sha-256=:X48E9qOokqqrvdts8nOJRJN3OWDUoyWxBf7kbu9DBPE=:",
        )
        .unwrap();
        assert!(matches!(&d[..], [ExpectedDigest::Sha256(v)] if v.len() == 32));
        assert!(parse_content_digest("md5=:AAAA:").is_err());
        assert!(parse_content_digest("sha-256=abc").is_err());
    }
}
