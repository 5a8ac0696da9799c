//! The review app's HTTP server (axum on tokio), bound to loopback by default.
//!
//! Safe by default: every response is generated from the run's tables (no file of OUT or of
//! anywhere else is served by path), unknown scenarios give 404, and the one state-changing
//! request, `POST /api/review`, must carry the session's random token in `x-review-token` and
//! a JSON body. A page of another origin can neither read the token nor send that header
//! without a CORS preflight this server never grants; requests whose `Host` is not the address
//! the server was started on are refused, which stops DNS rebinding.

use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex, RwLock, mpsc};

use anyhow::{Context, Result};
use axum::Router;
use axum::body::Body;
use axum::extract::{Path, Request, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::middleware::{self, Next};
use axum::response::{Html, IntoResponse, Redirect, Response};
use axum::routing::{get, post};
use schemas::{Decision, Output, ReviewRow};
use serde::Deserialize;
use serde_json::json;

use super::catalog::Catalog;
use super::decisions::Decisions;
use super::pages::{self, Session};

/// Longest reason and reviewer name accepted, characters.
const MAX_REASON: usize = 2000;
const MAX_NAME: usize = 100;

/// A decision to write, and where to say how it went.
type WriteRequest = (ReviewRow, tokio::sync::oneshot::Sender<Result<(), String>>);

struct App {
    catalog: Catalog,
    decisions: Arc<RwLock<Decisions>>,
    writer: Mutex<mpsc::Sender<WriteRequest>>,
    token: String,
    reviewer: Option<String>,
    /// `Host` values accepted; empty when bound to every interface (the user chose exposure).
    hosts: Vec<String>,
    thumbnails: Mutex<HashMap<String, Arc<Vec<u8>>>>,
}

/// A random token for this server's lifetime: std's per-process random hash keys, twice.
fn session_token() -> String {
    use std::hash::{BuildHasher, Hasher};
    let half = |salt: u64| {
        let mut hasher = std::collections::hash_map::RandomState::new().build_hasher();
        hasher.write_u64(salt ^ std::process::id() as u64);
        hasher.finish()
    };
    format!("{:016x}{:016x}", half(1), half(2))
}

/// The thread that owns the output and appends decisions: the output's blocking API must not
/// run on the server's async threads.
fn start_writer(output: Output, decisions: Arc<RwLock<Decisions>>) -> mpsc::Sender<WriteRequest> {
    let (tx, rx) = mpsc::channel::<WriteRequest>();
    std::thread::spawn(move || {
        for (row, reply) in rx {
            let mut decisions = decisions.write().expect("decisions lock");
            let result = decisions.append(&output, row).map_err(|e| format!("{e:#}"));
            let _ = reply.send(result);
        }
    });
    tx
}

/// Serves the app until the process is stopped. Prints the address (with the port the system
/// chose for port 0) as the first line of stdout.
pub fn serve(
    catalog: Catalog,
    output: Output,
    host: std::net::IpAddr,
    port: u16,
    reviewer: Option<String>,
) -> Result<()> {
    let decisions = Arc::new(RwLock::new(Decisions::load(&output)?));
    let reviewed = decisions.read().expect("decisions lock").latest().len();
    let writer = Mutex::new(start_writer(output, decisions.clone()));
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("starting the server's runtime")?;
    runtime.block_on(async move {
        let listener = tokio::net::TcpListener::bind(SocketAddr::new(host, port))
            .await
            .with_context(|| format!("binding {host}:{port} (is another server on that port? --port 0 picks a free one)"))?;
        let bound = listener.local_addr()?;
        let hosts = if host.is_unspecified() {
            Vec::new()
        } else {
            vec![bound.to_string(), format!("localhost:{}", bound.port())]
        };
        let entries = catalog.entries.len();
        let location = catalog.location.clone();
        let app = Arc::new(App {
            catalog,
            decisions,
            writer,
            token: session_token(),
            reviewer,
            hosts,
            thumbnails: Mutex::new(HashMap::new()),
        });
        let router = Router::new()
            .route("/", get(gallery))
            .route("/index.html", get(gallery))
            .route("/s/{slug}", get(|Path(slug): Path<String>| async move { Redirect::permanent(&format!("/s/{slug}/")) }))
            .route("/s/{slug}/", get(scenario))
            .route("/s/{slug}/index.html", get(scenario))
            .route("/s/{slug}/thumb.png", get(thumbnail))
            .route("/api/review", post(review))
            .fallback(|| async { (StatusCode::NOT_FOUND, "not found: the review app serves / and /s/<scenario>/\n") })
            .layer(middleware::from_fn_with_state(app.clone(), check_host))
            .with_state(app);
        println!("collisiongen review: {entries} scenarios of {location} ({reviewed} reviewed) at http://{bound}/ (Ctrl-C to stop)");
        use std::io::Write as _;
        let _ = std::io::stdout().flush();
        axum::serve(listener, router).await.context("serving")
    })
}

async fn check_host(State(app): State<Arc<App>>, request: Request, next: Next) -> Response {
    let host = request.headers().get(header::HOST).and_then(|h| h.to_str().ok()).unwrap_or("");
    if !app.hosts.is_empty() && !app.hosts.iter().any(|h| h == host) {
        return (StatusCode::MISDIRECTED_REQUEST, format!("this server answers for {} only\n", app.hosts.join(", ")))
            .into_response();
    }
    next.run(request).await
}

fn session(app: &App) -> Session<'_> {
    Session { token: Some(&app.token), reviewer: app.reviewer.as_deref() }
}

async fn gallery(State(app): State<Arc<App>>) -> Html<String> {
    let decisions = app.decisions.read().expect("decisions lock");
    let entries: Vec<_> = app.catalog.entries.iter().collect();
    Html(pages::gallery(&app.catalog.location, &entries, &decisions, &session(&app)))
}

fn unknown(slug: &str) -> Response {
    (StatusCode::NOT_FOUND, format!("no scenario `{slug}` in this run\n")).into_response()
}

async fn scenario(State(app): State<Arc<App>>, Path(slug): Path<String>) -> Response {
    let page = tokio::task::spawn_blocking(move || {
        let entry = app.catalog.by_slug(&slug).ok_or_else(|| slug.clone())?;
        let decisions = app.decisions.read().expect("decisions lock");
        pages::scenario(&app.catalog, entry, &decisions, &session(&app)).ok_or(slug)
    })
    .await;
    match page {
        Ok(Ok(html)) => Html(html).into_response(),
        Ok(Err(slug)) => unknown(&slug),
        Err(e) => (StatusCode::INTERNAL_SERVER_ERROR, format!("drawing the scenario failed: {e}\n")).into_response(),
    }
}

async fn thumbnail(State(app): State<Arc<App>>, Path(slug): Path<String>) -> Response {
    let png = tokio::task::spawn_blocking(move || {
        if let Some(png) = app.thumbnails.lock().expect("thumbnail cache").get(&slug) {
            return Some(png.clone());
        }
        let entry = app.catalog.by_slug(&slug)?;
        let png = Arc::new(pages::thumbnail(&app.catalog, entry)?);
        app.thumbnails.lock().expect("thumbnail cache").insert(slug, png.clone());
        Some(png)
    })
    .await
    .ok()
    .flatten();
    match png {
        Some(png) => ([(header::CONTENT_TYPE, "image/png")], Body::from(png.as_ref().clone())).into_response(),
        None => (StatusCode::NOT_FOUND, "no such scenario\n").into_response(),
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ReviewRequest {
    scenario_id: String,
    decision: Decision,
    #[serde(default)]
    reason: String,
    reviewer: String,
}

fn refuse(status: StatusCode, message: impl Into<String>) -> Response {
    (status, axum::Json(json!({ "error": message.into() }))).into_response()
}

async fn review(State(app): State<Arc<App>>, headers: HeaderMap, body: String) -> Response {
    if headers.get("x-review-token").and_then(|t| t.to_str().ok()) != Some(app.token.as_str()) {
        return refuse(StatusCode::FORBIDDEN, "missing or wrong x-review-token: reload the page this server served");
    }
    let json_body = headers
        .get(header::CONTENT_TYPE)
        .and_then(|t| t.to_str().ok())
        .is_some_and(|t| t.starts_with("application/json"));
    if !json_body {
        return refuse(StatusCode::UNSUPPORTED_MEDIA_TYPE, "send the decision as application/json");
    }
    let request: ReviewRequest = match serde_json::from_str(&body) {
        Ok(request) => request,
        Err(e) => {
            return refuse(
                StatusCode::BAD_REQUEST,
                format!("bad decision ({e}); expected {{scenario_id, decision: accept|reject, reason, reviewer}}"),
            );
        }
    };
    if !app.catalog.entries.iter().any(|e| e.scenario_id == request.scenario_id) {
        return refuse(StatusCode::NOT_FOUND, format!("no scenario `{}` in this run", request.scenario_id));
    }
    let reviewer = request.reviewer.trim().to_string();
    if reviewer.is_empty() || reviewer.chars().count() > MAX_NAME {
        return refuse(StatusCode::BAD_REQUEST, format!("the reviewer's name must have 1 to {MAX_NAME} characters"));
    }
    if request.reason.chars().count() > MAX_REASON {
        return refuse(StatusCode::BAD_REQUEST, format!("a reason has at most {MAX_REASON} characters"));
    }
    let decided_at_ms =
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_millis() as i64);
    let row = ReviewRow {
        scenario_id: request.scenario_id,
        decision: request.decision,
        reason: request.reason.trim().to_string(),
        reviewer,
        decided_at_ms,
    };
    let (reply, answer) = tokio::sync::oneshot::channel();
    if app.writer.lock().expect("writer lock").send((row.clone(), reply)).is_err() {
        return refuse(StatusCode::INTERNAL_SERVER_ERROR, "the decision writer stopped");
    }
    match answer.await {
        Ok(Ok(())) => axum::Json(json!(row)).into_response(),
        Ok(Err(e)) => refuse(StatusCode::INTERNAL_SERVER_ERROR, format!("the decision was not saved: {e}")),
        Err(_) => refuse(StatusCode::INTERNAL_SERVER_ERROR, "the decision writer stopped"),
    }
}
