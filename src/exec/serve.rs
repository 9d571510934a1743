//! The live view's server (`--serve ADDR`): the page, its frames as server-sent events, and the
//! current frame as JSON, over HTTP on the flight's runtime.
//!
//! The flight loop hands each tick's [`Frame`] to a `watch` channel ([`LiveFeed::publish`]),
//! which keeps only the latest: publishing never waits, and a slow or stalled browser only
//! misses frames. The server is its own task; each client's stream reads the latest frame every
//! [`PERIOD`] (4 Hz), whatever the flight loop does.
//! - `GET /`: the page ([`crate::view::live::page`]), drawn with the current frame;
//! - `GET /events`: `text/event-stream`, one `data:` line of frame JSON per period;
//! - `GET /frame`: the current frame as JSON.
use crate::view::live::{page, Frame};
use axum::extract::State;
use axum::http::header::CONTENT_TYPE;
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{Html, IntoResponse};
use axum::routing::get;
use axum::Router;
use std::convert::Infallible;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;
use swarm_mission::Mission;
use swarm_px4::Layout;
use tokio::sync::watch;

/// How often a client gets the latest frame (wall time).
pub const PERIOD: Duration = Duration::from_millis(250);

/// The flight loop's end of the live view: cheap to clone, never blocks.
#[derive(Debug, Clone)]
pub struct LiveFeed {
    frames: Arc<watch::Sender<Frame>>,
}

impl LiveFeed {
    /// Replaces the frame the clients see next.
    pub fn publish(&self, frame: Frame) {
        self.frames.send_replace(frame);
    }
}

#[derive(Clone)]
struct Served {
    mission: Arc<Mission>,
    layout: Layout,
    frames: watch::Receiver<Frame>,
}

/// Binds `addr` (port 0: an ephemeral one) and serves the live view of `mission`, its fleet on
/// the networks of `layout`, from a task of its own; the bound address and the feed for the
/// flight loop.
pub async fn serve(addr: SocketAddr, mission: Mission, layout: Layout) -> std::io::Result<(SocketAddr, LiveFeed)> {
    let listener = tokio::net::TcpListener::bind(addr).await?;
    let bound = listener.local_addr()?;
    if !bound.ip().is_loopback() {
        tracing::warn!(%bound, "the live view is served beyond this machine: anyone on the network can watch the mission");
    }
    let (tx, rx) = watch::channel(Frame::default());
    let app = Router::new()
        .route("/", get(index))
        .route("/events", get(events))
        .route("/frame", get(current))
        .with_state(Served { mission: Arc::new(mission), layout, frames: rx });
    tokio::spawn(async move {
        if let Err(e) = axum::serve(listener, app).await {
            tracing::warn!("live view stopped: {e}");
        }
    });
    Ok((bound, LiveFeed { frames: Arc::new(tx) }))
}

async fn index(State(s): State<Served>) -> Html<String> {
    let frame = s.frames.borrow().clone();
    Html(page(&s.mission, s.layout, &frame))
}

async fn current(State(s): State<Served>) -> impl IntoResponse {
    let json = serde_json::to_string(&*s.frames.borrow()).expect("frames serialise");
    ([(CONTENT_TYPE, "application/json")], json)
}

async fn events(State(s): State<Served>) -> impl IntoResponse {
    let stream = futures_util::stream::unfold(s.frames, |frames| async move {
        tokio::time::sleep(PERIOD).await;
        let json = serde_json::to_string(&*frames.borrow()).expect("frames serialise");
        Some((Ok::<_, Infallible>(Event::default().data(json)), frames))
    });
    Sse::new(stream).keep_alive(KeepAlive::default())
}
