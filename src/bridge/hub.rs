//! What the port task and the page's socket share: the glove's bytes and status messages on
//! their way to the page, the page's bytes on their way to the glove, the port's present state
//! for a page that connects later, and the one client slot.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

use axum::body::Bytes;
use tokio::sync::{broadcast, mpsc};

use bioglove_wire::bridge::Status;

/// About 40 s of the glove's stream in the typical chunk size: slack for a page that stalls.
const TO_PAGE_CAPACITY: usize = 4096;
/// Page → glove messages waiting for the port (the glove only understands `cal`).
const TO_GLOVE_CAPACITY: usize = 64;

/// A message on its way to the page.
#[derive(Debug, Clone)]
pub enum ToPage {
    /// Bytes from the glove, unchanged.
    Bytes(Bytes),
    /// A status message.
    Status(Status),
}

/// The shared state of one bridge.
#[derive(Debug)]
pub struct Hub {
    to_page: broadcast::Sender<ToPage>,
    /// The status messages that describe the port now, for a page that connects.
    present: Mutex<Vec<Status>>,
    to_glove: mpsc::Sender<Bytes>,
    client_connected: Arc<AtomicBool>,
}

impl Hub {
    /// A hub, and the receiving end of the page's bytes for the port task.
    pub fn new() -> (Arc<Hub>, mpsc::Receiver<Bytes>) {
        let (to_glove, from_page) = mpsc::channel(TO_GLOVE_CAPACITY);
        let hub = Hub {
            to_page: broadcast::channel(TO_PAGE_CAPACITY).0,
            present: Mutex::new(Vec::new()),
            to_glove,
            client_connected: Arc::new(AtomicBool::new(false)),
        };
        (Arc::new(hub), from_page)
    }

    /// Forwards the glove's bytes to the page, if one is connected.
    pub fn glove_bytes(&self, bytes: Bytes) {
        // No receiver: no page, and the bytes have nowhere to go, as on an unread serial line.
        let _ = self.to_page.send(ToPage::Bytes(bytes));
    }

    /// Tells the page `status` (a passing event: not repeated to pages that connect later).
    pub fn tell(&self, status: Status) {
        let _ = self.to_page.send(ToPage::Status(status));
    }

    /// The port changed state: tells the page `status`, and `present` becomes what pages that
    /// connect later are told.
    pub fn set_state(&self, status: Status, present: Vec<Status>) {
        // Under the lock, so a page that subscribes meanwhile gets either the old state and
        // this message, or the new state only.
        let mut now = self.present.lock().unwrap_or_else(PoisonError::into_inner);
        *now = present;
        self.tell(status);
    }

    /// Adds `status` to the present state and tells it to the page.
    pub fn add_state(&self, status: Status) {
        let mut now = self.present.lock().unwrap_or_else(PoisonError::into_inner);
        now.push(status.clone());
        self.tell(status);
    }

    /// The present state, and the messages from now on.
    pub fn subscribe(&self) -> (Vec<Status>, broadcast::Receiver<ToPage>) {
        let now = self.present.lock().unwrap_or_else(PoisonError::into_inner);
        (now.clone(), self.to_page.subscribe())
    }

    /// Queues the page's bytes for the glove.
    pub async fn page_bytes(&self, bytes: Bytes) {
        // The port task lives as long as the bridge.
        let _ = self.to_glove.send(bytes).await;
    }

    /// The client slot, unless a page holds it already.
    pub fn claim_client(&self) -> Option<ClientSlot> {
        self.client_connected
            .compare_exchange(false, true, Ordering::AcqRel, Ordering::Acquire)
            .ok()
            .map(|_| ClientSlot(Arc::clone(&self.client_connected)))
    }
}

/// The right to be the one connected page; given back when dropped.
#[derive(Debug)]
pub struct ClientSlot(Arc<AtomicBool>);

impl Drop for ClientSlot {
    fn drop(&mut self) {
        self.0.store(false, Ordering::Release);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_client_at_a_time() {
        let (hub, _from_page) = Hub::new();
        let first = hub.claim_client().unwrap();
        assert!(hub.claim_client().is_none());
        drop(first);
        assert!(hub.claim_client().is_some());
    }

    #[test]
    fn a_page_that_connects_later_gets_the_present_state_then_what_follows() {
        let (hub, _from_page) = Hub::new();
        let error = |message: &str| Status::Error {
            message: message.into(),
        };
        hub.set_state(error("old"), vec![error("old")]);
        hub.set_state(error("now"), vec![error("now")]);
        hub.add_state(error("also"));
        hub.tell(error("passing"));
        let (present, mut rx) = hub.subscribe();
        assert_eq!(present, vec![error("now"), error("also")]);
        hub.glove_bytes(Bytes::from_static(b"*1#"));
        assert!(matches!(rx.try_recv(), Ok(ToPage::Bytes(b)) if b == "*1#"));
        assert!(rx.try_recv().is_err());
    }
}
