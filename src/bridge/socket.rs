//! The page's side: the WebSocket at `/glove`, for one allowed page at a time.

use std::sync::Arc;
use std::time::Duration;

use axum::Router;
use axum::extract::State;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{IntoResponse as _, Response};
use axum::routing::get;
use tokio::sync::broadcast::error::RecvError;
use tokio::time::Instant;

use super::hub::{ClientSlot, Hub, ToPage};
use super::origin::AllowedOrigins;
use bioglove_wire::bridge::Status;

/// The path of the WebSocket.
pub const PATH: &str = "/glove";
/// The largest message a page may send (the glove only understands `cal`).
const MAX_FROM_PAGE: usize = 4096;
/// A ping this often keeps the connection checked...
const PING_EVERY: Duration = Duration::from_secs(15);
/// ...and a page silent for this long (not even a pong) is gone: its slot is freed.
const SILENT_LIMIT: Duration = Duration::from_secs(45);

#[derive(Debug, Clone)]
struct BridgeState {
    hub: Arc<Hub>,
    origins: Arc<AllowedOrigins>,
}

/// The bridge's routes.
pub fn router(hub: Arc<Hub>, origins: AllowedOrigins) -> Router {
    Router::new()
        .route(PATH, get(glove))
        .with_state(BridgeState {
            hub,
            origins: Arc::new(origins),
        })
}

async fn glove(
    State(state): State<BridgeState>,
    headers: HeaderMap,
    upgrade: WebSocketUpgrade,
) -> Response {
    // Any page the clinician visits can open a WebSocket to loopback; the browser says which
    // page it is in `Origin`, and only the configured server's pages get the glove.
    let origin = headers
        .get(header::ORIGIN)
        .map(|v| v.to_str().unwrap_or("(not text)"));
    if !state.origins.allows(origin) {
        tracing::warn!(
            origin = origin.unwrap_or("(none)"),
            "refused a page whose origin is not allowed"
        );
        return (
            StatusCode::FORBIDDEN,
            "this page is not allowed to use the glove (see the bridge's --allow-origin)\n",
        )
            .into_response();
    }
    let Some(slot) = state.hub.claim_client() else {
        tracing::warn!("refused a second page: one is connected already");
        return (
            StatusCode::CONFLICT,
            "another page is using the glove: close it first\n",
        )
            .into_response();
    };
    tracing::info!(origin = origin.unwrap_or_default(), "page connected");
    // The slot moves into the session and is freed when it ends, or when the upgrade fails.
    upgrade
        .max_message_size(MAX_FROM_PAGE)
        .on_upgrade(move |socket| session(socket, state.hub, slot))
}

/// One page's connection: the present state first, then the glove's bytes and status messages
/// to it, its bytes to the glove.
async fn session(mut socket: WebSocket, hub: Arc<Hub>, _slot: ClientSlot) {
    let (present, mut to_page) = hub.subscribe();
    for status in present {
        if send_status(&mut socket, &status).await.is_err() {
            return;
        }
    }
    let mut ping = tokio::time::interval_at(Instant::now() + PING_EVERY, PING_EVERY);
    let mut last_heard = Instant::now();
    loop {
        let sent = tokio::select! {
            message = to_page.recv() => match message {
                Ok(ToPage::Bytes(bytes)) => socket.send(Message::Binary(bytes)).await,
                Ok(ToPage::Status(status)) => send_status(&mut socket, &status).await,
                Err(RecvError::Lagged(lost_messages)) => {
                    send_status(&mut socket, &Status::Overrun { lost_messages }).await
                }
                Err(RecvError::Closed) => break,
            },
            received = socket.recv() => {
                last_heard = Instant::now();
                match received {
                    Some(Ok(Message::Binary(bytes))) => {
                        hub.page_bytes(bytes).await;
                        Ok(())
                    }
                    Some(Ok(Message::Text(_))) => {
                        let message = "send the glove's bytes as binary messages".to_owned();
                        send_status(&mut socket, &Status::Error { message }).await
                    }
                    // Pings are answered by the WebSocket layer; pongs only show it is alive.
                    Some(Ok(Message::Ping(_) | Message::Pong(_))) => Ok(()),
                    Some(Ok(Message::Close(_)) | Err(_)) | None => break,
                }
            }
            _ = ping.tick() => {
                if last_heard.elapsed() > SILENT_LIMIT {
                    tracing::warn!("the page stopped answering: dropping it");
                    break;
                }
                socket.send(Message::Ping(Default::default())).await
            }
        };
        if sent.is_err() {
            break;
        }
    }
    tracing::info!("page disconnected");
}

async fn send_status(socket: &mut WebSocket, status: &Status) -> Result<(), axum::Error> {
    socket.send(Message::Text(status.to_json().into())).await
}
