// Sending an outbox entry through the REST API with the page's session cookie and CSRF token:
// POST /api/v1/evaluations (idempotent on the uuid: a retry of the same fields answers 200),
// then PUT its raw log, gzip-compressed when the browser can, with a Content-Digest the server
// checks (sending the same log again changes nothing). Only when both are stored does the entry
// leave the outbox, so a failure anywhere is retried without doubling anything.

/** A failure that retrying will not fix (the server refused the content). */
export class Refused extends Error {}

/** A failure that a retry may fix (no network, server busy or restarting). */
export class Transient extends Error {}

/** The sign-in has ended (signed out, or past the session's absolute lifetime): the user has to
 *  sign in again before anything can be sent. */
export class SignedOut extends Transient {}

/** The browser is signed in, but as someone else than the user the evaluation belongs to. */
export class OtherUser extends SignedOut {}

/** The server no longer takes the page's CSRF token (the session changed under the page). */
class StaleToken extends Transient {}

function csrfToken() {
  try { return JSON.parse(document.body.getAttribute('hx-headers') || '{}')['X-CSRF-Token'] || ''; } catch (e) { return ''; }
}

/** Puts `token` wherever the page carries its CSRF token (htmx headers, forms such as sign-out). */
function useToken(token) {
  document.body.setAttribute('hx-headers', JSON.stringify({ 'X-CSRF-Token': token }));
  for (const input of document.querySelectorAll('input[type=hidden][name=csrf]')) { input.value = token; }
}

/**
 * Asks the server who this browser is signed in as now, and takes the session's CSRF token:
 * after a new sign-in (in another tab) the page's token is the old session's. Answers
 * `'signed-in'` (token taken), `'signed-out'`, `'other-user'` (signed in, but not as `user`: the
 * page's outbox belongs to `user`, so nothing is taken) or `'offline'`.
 */
export async function refreshSession(user) {
  let r;
  try {
    r = await fetch('/account/session', { credentials: 'same-origin', cache: 'no-store' });
  } catch (e) { return 'offline'; }
  if (r.status === 401) { return 'signed-out'; }
  if (!r.ok) { return 'offline'; }
  const s = await r.json();
  if (String(s.user_id) !== String(user)) { return 'other-user'; }
  useToken(s.csrf_token);
  return 'signed-in';
}

async function problemText(r) {
  try {
    const p = await r.json();
    const fields = (p.errors || []).map((e) => e.field + ': ' + e.message).join('; ');
    return (p.detail || p.title || ('HTTP ' + r.status)) + (fields ? ' (' + fields + ')' : '');
  } catch (e) { return 'HTTP ' + r.status; }
}

async function send(url, init) {
  let r;
  try {
    r = await fetch(url, { credentials: 'same-origin', ...init });
  } catch (e) {
    throw new Transient('No connection to the server; it will be sent automatically when the connection is back.');
  }
  if (r.ok) { return r; }
  const text = await problemText(r);
  if (r.status === 401) { throw new SignedOut('Your sign-in has ended: sign in again and it will be sent.'); }
  if (r.status === 403 && /CSRF/i.test(text)) { throw new StaleToken('The page is out of date: reload it and it will be sent. ' + text); }
  if (r.status >= 500 || r.status === 408 || r.status === 429) { throw new Transient('The server could not take it now (' + text + '); it will try again.'); }
  throw new Refused(text);
}

async function gzip(bytes) {
  if (!('CompressionStream' in window)) { return null; }
  const stream = new Blob([bytes]).stream().pipeThrough(new CompressionStream('gzip'));
  return new Uint8Array(await new Response(stream).arrayBuffer());
}

function base64(bytes) {
  let s = '';
  for (let i = 0; i < bytes.length; i += 0x8000) { s += String.fromCharCode.apply(null, bytes.subarray(i, i + 0x8000)); }
  return btoa(s);
}

/** Uploads `upload` (an EvaluationUpload) of `user` and its raw log `log` (Uint8Array); with a
 *  stale CSRF token it takes the session's current one and tries once more. */
export async function uploadEvaluation(user, upload, log) {
  try {
    await uploadOnce(upload, log);
  } catch (err) {
    if (!(err instanceof StaleToken)) { throw err; }
    const now = await refreshSession(user);
    if (now === 'signed-out') { throw new SignedOut('Your sign-in has ended: sign in again and it will be sent.'); }
    if (now === 'other-user') { throw new OtherUser('This browser is now signed in as someone else: sign in again as the clinician who recorded it and it will be sent.'); }
    if (now !== 'signed-in') { throw err; }
    await uploadOnce(upload, log);
  }
}

async function uploadOnce(upload, log) {
  const csrf = csrfToken();
  await send('/api/v1/evaluations', {
    method: 'POST',
    headers: { 'Content-Type': 'application/json', 'X-CSRF-Token': csrf },
    body: JSON.stringify(upload),
  });
  const compressed = await gzip(log);
  const body = compressed || log;
  const digest = new Uint8Array(await crypto.subtle.digest('SHA-256', body));
  const headers = { 'Content-Type': 'text/plain', 'X-CSRF-Token': csrf, 'Content-Digest': 'sha-256=:' + base64(digest) + ':' };
  if (compressed) { headers['Content-Encoding'] = 'gzip'; }
  await send('/api/v1/evaluations/' + encodeURIComponent(upload.uuid) + '/raw-log', { method: 'PUT', headers, body });
}
