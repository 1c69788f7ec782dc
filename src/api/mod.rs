//! The HTTP service: routes, state, middleware, and the server's life (start, shutdown).
//!
//! Handlers stay thin: extract, convert to domain types, call the core (on the blocking pool
//! for anything that computes), convert back.

mod auth;
mod bodies;
mod cascades;
mod code;
mod config;
mod contract;
mod deadline;
mod diagnoses;
mod error;
mod extract;
mod health;
mod idempotency;
mod jobs;
mod machines;
mod measurements;
mod metrics;
mod plots;
mod presets;
mod recordings;
mod router;
mod runups;
mod simulations;
mod slot;
mod submit;
mod transport;
mod upload;
mod waveforms;
mod web;

pub use code::Code;
pub use config::{Database, LogFormat, ServiceConfig};
pub use error::{ApiError, PROBLEM_JSON, Problem};
pub use router::openapi_json;
pub use slot::DiagnosisPermits;

use std::io::IsTerminal;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use axum::Router;
use tokio::net::TcpListener;
use tokio::sync::watch;
use tracing_subscriber::filter::Targets;

use crate::jobs::{JobRunner, JobStore, RunnerConfig, replica_name};
use crate::machines::MachineStore;
use crate::store::{KEY_LIFETIME_SECONDS, KeyStore, PgStore, SqliteStore};

/// What every handler shares.
#[derive(Clone)]
pub struct AppState {
    pub runner: Arc<JobRunner>,
    pub config: Arc<ServiceConfig>,
    /// Machines and their measurements, in the same store as the jobs.
    pub machines: Arc<dyn MachineStore>,
    /// Permits for measurement diagnoses, as many as jobs run at once. The diagnosis itself
    /// holds its permit (it moves into the blocking task), so a request that times out or
    /// whose client goes does not free it while the diagnosis runs.
    pub diagnoses: Arc<DiagnosisPermits>,
    /// Idempotency keys, in the same store.
    pub keys: Arc<dyn KeyStore>,
}

impl AppState {
    pub fn new(
        runner: Arc<JobRunner>,
        machines: Arc<dyn MachineStore>,
        keys: Arc<dyn KeyStore>,
        config: ServiceConfig,
    ) -> Self {
        Self {
            keys,
            diagnoses: Arc::new(DiagnosisPermits::new(config.max_running())),
            runner,
            config: Arc::new(config),
            machines,
        }
    }
}

/// Builds the router with every route, layer and the API documentation.
pub fn router(state: AppState) -> Result<Router, String> {
    router::routes(state)
}

/// A server started by [`start`].
pub struct RunningServer {
    /// The address it listens on (port 0 in the settings becomes the real port here).
    pub address: SocketAddr,
    stop: watch::Sender<bool>,
    task: tokio::task::JoinHandle<Result<(), String>>,
}

impl RunningServer {
    /// Asks the server to stop as on SIGTERM and waits for it.
    pub async fn stop(self) -> Result<(), String> {
        self.stop.send_replace(true);
        self.task.await.map_err(|e| e.to_string())?
    }

    /// Waits until the server stops on its own (a signal).
    pub async fn finished(self) -> Result<(), String> {
        self.task.await.map_err(|e| e.to_string())?
    }
}

/// Opens the store, runs the jobs left from a previous run, binds and serves until stopped.
pub async fn start(config: ServiceConfig) -> Result<RunningServer, String> {
    let retention = config.retention()?;
    let max_job_time = config.max_job_time()?;
    let header_read_timeout = config.header_read_timeout()?;
    // Settings that can refuse the start are checked before any job is resumed.
    auth::Tokens::from_config(&config)?;
    let lease = config.lease()?;
    let (jobs, machines, keys) = open_store(&config.store()?, config.create_database).await?;
    let runner = JobRunner::new(
        jobs,
        RunnerConfig {
            max_running: config.max_running(),
            queue_capacity: config.queue_capacity,
            max_attempts: 3,
            retention,
            max_job_time,
            max_result_bytes: config.max_job_memory,
            lease,
            poll_interval: RunnerConfig::POLL_INTERVAL,
        },
        replica_name(config.replica_name.as_deref()),
    );
    let pruning = tokio::spawn(prune_every_minute(runner.clone(), keys.clone()));
    runner.start().await.map_err(|e| e.to_string())?;
    let listener = TcpListener::bind(config.listen)
        .await
        .map_err(|e| format!("cannot listen on {}: {e}", config.listen))?;
    let address = listener.local_addr().map_err(|e| e.to_string())?;
    let grace = Duration::from_secs_f64(config.shutdown_grace.max(0.0));
    let limits = transport::ConnectionLimits {
        header_read_timeout,
        max_connections: transport::fit_open_files(config.max_connections),
        shutdown_grace: grace,
    };
    let raw_retention = config.raw_retention_days.max(0.0) * 86_400.0;
    let replica = runner.replica().to_owned();
    let state = AppState::new(runner.clone(), machines.clone(), keys, config);
    let expiry = tokio::spawn(expire_samples_every_hour(machines, raw_retention));
    let app = router(state)?;
    let (stop, mut stopped) = watch::channel(false);
    let task = tokio::spawn(async move {
        let shutdown = async move {
            tokio::select! {
                _ = stopped.wait_for(|s| *s) => {}
                () = termination() => {}
            }
            tracing::info!("shutting down: running jobs go back to the queue for the next start");
        };
        transport::serve(listener, app, limits, shutdown).await;
        pruning.abort();
        expiry.abort();
        runner.shutdown(grace).await;
        Ok(())
    });
    tracing::info!(
        %address,
        %replica,
        max_connections = limits.max_connections,
        header_read_timeout_s = header_read_timeout.as_secs_f64(),
        "rotordiag listening"
    );
    Ok(RunningServer {
        address,
        stop,
        task,
    })
}

/// The stores `database` names: one object behind both traits. Never a fallback: a database
/// that cannot be opened is the error, with its cause.
async fn open_store(database: &Database, create: bool) -> Result<Stores, String> {
    let named = database.display();
    let target = database.clone();
    let opened = tokio::task::spawn_blocking(move || match target {
        Database::Sqlite(path) => SqliteStore::open_or_create(&path, create).map(both_traits),
        Database::Postgres(url) => PgStore::open(&url).map(both_traits),
    })
    .await
    .map_err(|e| e.to_string())?;
    opened.map_err(|e| format!("--database {named}: {e}"))
}

/// One store as its jobs, its machines and its idempotency keys.
type Stores = (Arc<dyn JobStore>, Arc<dyn MachineStore>, Arc<dyn KeyStore>);

/// One store behind each of its traits.
fn both_traits<S: JobStore + MachineStore + KeyStore + 'static>(store: S) -> Stores {
    let store = Arc::new(store);
    (store.clone(), store.clone(), store)
}

/// SIGINT or SIGTERM.
async fn termination() {
    let interrupt = tokio::signal::ctrl_c();
    #[cfg(unix)]
    {
        let mut terminate =
            match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
                Ok(signal) => signal,
                Err(_) => return std::future::pending().await,
            };
        tokio::select! {
            _ = interrupt => {}
            _ = terminate.recv() => {}
        }
    }
    #[cfg(not(unix))]
    let _ = interrupt.await;
}

/// Sets up logging as the settings ask: text or JSON lines, levels from `RUST_LOG` (default
/// info) as a level or `target=level` pairs, comma-separated (`info,rotordiag=debug`). An
/// unreadable `RUST_LOG` is said on stderr and the default used.
pub fn init_logging(format: LogFormat) {
    use tracing_subscriber::layer::SubscriberExt;
    use tracing_subscriber::util::SubscriberInitExt;
    let wanted = std::env::var("RUST_LOG").unwrap_or_default();
    let filter = match wanted.trim() {
        "" => Ok(Targets::new().with_default(tracing::Level::INFO)),
        text => text.parse::<Targets>(),
    }
    .unwrap_or_else(|e| {
        eprintln!("RUST_LOG: {e}; logging at info");
        Targets::new().with_default(tracing::Level::INFO)
    });
    let registry = tracing_subscriber::registry().with(filter);
    // Colours only for a person at a terminal: a file, a pipe or a log collector gets plain
    // text (the logs go to stdout).
    let layer = tracing_subscriber::fmt::layer().with_ansi(std::io::stdout().is_terminal());
    let _ = match format {
        LogFormat::Text => registry.with(layer).try_init(),
        LogFormat::Json => registry.with(layer.json()).try_init(),
    };
}

/// Removes the ended jobs past the retention and the idempotency keys past their lifetime, at
/// the start and every minute after.
async fn prune_every_minute(runner: Arc<JobRunner>, keys: Arc<dyn KeyStore>) {
    let mut every = tokio::time::interval(Duration::from_secs(60));
    loop {
        every.tick().await;
        if let Err(error) = runner.prune().await {
            tracing::warn!(%error, "pruning ended jobs failed; the next minute tries again");
        }
        let keys = keys.clone();
        let before = crate::store::now() - KEY_LIFETIME_SECONDS;
        match tokio::task::spawn_blocking(move || keys.prune_keys(before)).await {
            Ok(Ok(_)) => {}
            Ok(Err(error)) => {
                tracing::warn!(%error, "pruning idempotency keys failed; the next minute tries again")
            }
            Err(error) => tracing::warn!(%error, "pruning idempotency keys panicked"),
        }
    }
}

/// Drops measurements' raw samples past their retention, at the start and every hour after.
async fn expire_samples_every_hour(store: Arc<dyn MachineStore>, retention: f64) {
    let mut every = tokio::time::interval(Duration::from_secs(3600));
    loop {
        every.tick().await;
        let store = store.clone();
        let cut = crate::store::now() - retention;
        match tokio::task::spawn_blocking(move || store.expire_samples(cut)).await {
            Ok(Ok(0)) => {}
            Ok(Ok(dropped)) => {
                tracing::info!(measurements = dropped, "raw samples past retention dropped")
            }
            Ok(Err(error)) => {
                tracing::warn!(%error, "dropping raw samples failed; the next hour tries again")
            }
            Err(error) => tracing::warn!(%error, "dropping raw samples panicked"),
        }
    }
}
