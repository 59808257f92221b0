// The outbox: evaluations and their raw logs in the browser's IndexedDB, written as they are
// recorded, so a closed tab, a crash or a lost network loses nothing. An entry belongs to the
// signed-in user (their id); it leaves only once the server has both the evaluation and its log,
// or when its user discards it by hand.
//
// Stores: `entries` (key `id`, the evaluation's uuid) and `chunks` (key [id, seq]): the raw log
// in the order written. An entry's `state` is `recording` (being measured, or interrupted) or
// `ready` (finished, waiting for the upload, with its `upload` body).

const DB_NAME = 'bioglove-outbox';
const DB_VERSION = 1;

let opened = null;

function request(r) {
  return new Promise((resolve, reject) => {
    r.onsuccess = () => resolve(r.result);
    r.onerror = () => reject(r.error);
  });
}

function done(tx) {
  return new Promise((resolve, reject) => {
    tx.oncomplete = () => resolve();
    tx.onerror = () => reject(tx.error);
    tx.onabort = () => reject(tx.error || new Error('IndexedDB transaction aborted'));
  });
}

/** Opens (and on first use creates) the database. */
export function open() {
  if (!opened) {
    opened = new Promise((resolve, reject) => {
      if (!('indexedDB' in window)) {
        reject(new Error('This browser keeps no local storage (IndexedDB): evaluations could be lost. Use a current Chrome or Edge, not a private window.'));
        return;
      }
      const r = indexedDB.open(DB_NAME, DB_VERSION);
      r.onupgradeneeded = () => {
        const db = r.result;
        const entries = db.createObjectStore('entries', { keyPath: 'id' });
        entries.createIndex('user', 'user');
        db.createObjectStore('chunks', { keyPath: ['id', 'seq'] });
      };
      r.onsuccess = () => resolve(r.result);
      r.onerror = () => reject(r.error);
    });
  }
  return opened;
}

/** Writes an entry (insert or replace). */
export async function putEntry(entry) {
  const db = await open();
  const tx = db.transaction('entries', 'readwrite');
  tx.objectStore('entries').put({ ...entry, updated_ms: Date.now() });
  await done(tx);
}

/** Sets the fields `change(entry)` returns on the entry `id`, read and written in one
 *  transaction (so a concurrent `appendChunk` keeps its count); the entry as stored now. */
export async function patchEntry(id, change) {
  const db = await open();
  const tx = db.transaction('entries', 'readwrite');
  const entries = tx.objectStore('entries');
  const entry = await request(entries.get(id));
  if (!entry) { tx.abort(); throw new Error('outbox entry ' + id + ' is gone'); }
  Object.assign(entry, change(entry), { updated_ms: Date.now() });
  entries.put(entry);
  await done(tx);
  return entry;
}

/** The entry `id`, or undefined. */
export async function getEntry(id) {
  const db = await open();
  return request(db.transaction('entries').objectStore('entries').get(id));
}

/** Every entry of `user`, oldest first. */
export async function entriesOf(user) {
  const db = await open();
  const all = await request(db.transaction('entries').objectStore('entries').index('user').getAll(String(user)));
  return all.sort((a, b) => a.started_unix_ms - b.started_unix_ms);
}

/** How many entries of `user` have not reached the server. */
export async function unsentCount(user) {
  return (await entriesOf(user)).length;
}

/** Appends a piece of raw log and records it in the entry, in one transaction: the entry's
 *  `bytes` and `seq` never count a chunk that is not stored. */
export async function appendChunk(id, bytes) {
  const db = await open();
  const tx = db.transaction(['entries', 'chunks'], 'readwrite');
  const entries = tx.objectStore('entries');
  const entry = await request(entries.get(id));
  if (!entry) { tx.abort(); throw new Error('outbox entry ' + id + ' is gone'); }
  tx.objectStore('chunks').put({ id, seq: entry.seq, bytes });
  entry.seq += 1;
  entry.bytes += bytes.length;
  entry.updated_ms = Date.now();
  entries.put(entry);
  await done(tx);
  return entry;
}

/** The raw log kept for `id`, whole. */
export async function rawLogOf(id) {
  const db = await open();
  const range = IDBKeyRange.bound([id, 0], [id, Number.MAX_SAFE_INTEGER]);
  const chunks = await request(db.transaction('chunks').objectStore('chunks').getAll(range));
  chunks.sort((a, b) => a.seq - b.seq);
  const total = chunks.reduce((n, c) => n + c.bytes.length, 0);
  const out = new Uint8Array(total);
  let at = 0;
  for (const c of chunks) { out.set(c.bytes, at); at += c.bytes.length; }
  return out;
}

/** A new entry `entry` whose raw log is a copy of `fromId`'s so far ("save & continue"). */
export async function copyAs(fromId, entry) {
  const log = await rawLogOf(fromId);
  const db = await open();
  const tx = db.transaction(['entries', 'chunks'], 'readwrite');
  tx.objectStore('chunks').put({ id: entry.id, seq: 0, bytes: log });
  tx.objectStore('entries').put({ ...entry, seq: 1, bytes: log.length, updated_ms: Date.now() });
  await done(tx);
}

/** Removes an entry and its raw log. */
export async function removeEntry(id) {
  const db = await open();
  const tx = db.transaction(['entries', 'chunks'], 'readwrite');
  tx.objectStore('entries').delete(id);
  tx.objectStore('chunks').delete(IDBKeyRange.bound([id, 0], [id, Number.MAX_SAFE_INTEGER]));
  await done(tx);
}
