//! Service settings: each a command-line flag and a `ROTORDIAG_*` environment variable.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use clap::{Args, ValueEnum};

use crate::app::limits::Limits;
use crate::jobs::Retention;

/// The store `--database` selects.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Database {
    /// An SQLite file: the embedded default, for one replica.
    Sqlite(PathBuf),
    /// A PostgreSQL URL, shared by replicas.
    Postgres(String),
}

impl Database {
    /// How it is named in messages: a URL without its password.
    pub fn display(&self) -> String {
        match self {
            Self::Sqlite(path) => path.display().to_string(),
            Self::Postgres(url) => redact_password(url),
        }
    }
}

/// Whether `text` reads as libpq's `host=… dbname=…` form, which must not be taken for an
/// SQLite file name.
fn looks_like_libpq_keywords(text: &str) -> bool {
    const KEYWORDS: [&str; 6] = ["host", "hostaddr", "port", "dbname", "user", "password"];
    text.split_whitespace().any(|word| {
        word.split_once('=')
            .is_some_and(|(key, _)| KEYWORDS.contains(&key))
    })
}

/// `url` with the password of its user part replaced by `***`.
fn redact_password(url: &str) -> String {
    let Some((scheme, rest)) = url.split_once("://") else {
        return url.to_owned();
    };
    let Some((user_part, host_part)) = rest.rsplit_once('@') else {
        return url.to_owned();
    };
    match user_part.split_once(':') {
        Some((user, _)) => format!("{scheme}://{user}:***@{host_part}"),
        None => url.to_owned(),
    }
}

/// How log lines are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LogFormat {
    /// Human-readable lines.
    Text,
    /// One JSON object per line.
    Json,
}

/// Every setting of `rotordiag serve`.
#[derive(Debug, Clone, PartialEq, Args)]
pub struct ServiceConfig {
    /// Address to listen on.
    #[arg(long, env = "ROTORDIAG_LISTEN", default_value = "127.0.0.1:8080")]
    pub listen: SocketAddr,
    /// Where jobs, machines and measurements are kept: an SQLite file (one replica), or a
    /// `postgres://user:password@host:port/database` URL that replicas share.
    #[arg(
        long,
        env = "ROTORDIAG_DATABASE",
        default_value = "rotordiag.db",
        hide_env_values = true
    )]
    pub database: String,
    /// Make a new database in the SQLite file `--database` names even when it is empty, or an
    /// SQLite database without this service's tables; without it such a file is refused (a
    /// path with no file is always created).
    #[arg(long, env = "ROTORDIAG_CREATE_DATABASE")]
    pub create_database: bool,
    /// This replica's name in jobs it runs (default: the host's name); a random suffix keeps
    /// each start's leases its own.
    #[arg(long, env = "ROTORDIAG_REPLICA_NAME")]
    pub replica_name: Option<String>,
    /// How long a replica's claim on a running job lasts without renewal, s; renewed every
    /// third of it. A replica that dies leaves its jobs to another this long after.
    #[arg(long, env = "ROTORDIAG_LEASE_SECONDS", default_value_t = 15.0)]
    pub lease_seconds: f64,
    /// Jobs running at once (default: the number of cores).
    #[arg(long, env = "ROTORDIAG_MAX_RUNNING")]
    pub max_running: Option<usize>,
    /// Jobs waiting to run before submissions are answered 503.
    #[arg(long, env = "ROTORDIAG_QUEUE_CAPACITY", default_value_t = 64)]
    pub queue_capacity: usize,
    /// Largest JSON body, bytes.
    #[arg(long, env = "ROTORDIAG_JSON_BODY_LIMIT", default_value_t = 4 << 20)]
    pub json_body_limit: usize,
    /// Largest multipart upload, bytes.
    #[arg(long, env = "ROTORDIAG_UPLOAD_BODY_LIMIT", default_value_t = 64 << 20)]
    pub upload_body_limit: usize,
    /// Request bodies being received and handled at once, bytes in all: a request that does
    /// not fit (counted at its Content-Length, or at the upload limit when it declares none)
    /// is answered 503 with Retry-After.
    #[arg(long, env = "ROTORDIAG_BODY_BYTES_IN_FLIGHT", default_value_t = 256 << 20)]
    pub body_bytes_in_flight: usize,
    /// Largest simulated time (transient + record) of one job, s.
    #[arg(long, env = "ROTORDIAG_MAX_SIMULATED_SECONDS", default_value_t = 60.0)]
    pub max_simulated_seconds: f64,
    /// Largest number of samples per recorded channel of a simulation.
    #[arg(
        long,
        env = "ROTORDIAG_MAX_SAMPLES_PER_CHANNEL",
        default_value_t = 1_000_000
    )]
    pub max_samples_per_channel: usize,
    /// Largest number of channels of a simulation.
    #[arg(long, env = "ROTORDIAG_MAX_CHANNELS", default_value_t = 32)]
    pub max_channels: usize,
    /// Largest memory a simulation job may need for its records, bytes (estimated as
    /// channels × samples × 24: the samples, the FFT buffer, the spectrum).
    #[arg(long, env = "ROTORDIAG_MAX_JOB_MEMORY", default_value_t = 1 << 30)]
    pub max_job_memory: usize,
    /// Largest number of nodes of a rotor system.
    #[arg(long, env = "ROTORDIAG_MAX_NODES", default_value_t = 200)]
    pub max_nodes: usize,
    /// Largest number of degrees of freedom of a rotor system: 2 × (nodes + pedestals).
    #[arg(long, env = "ROTORDIAG_MAX_DEGREES_OF_FREEDOM", default_value_t = 500)]
    pub max_degrees_of_freedom: usize,
    /// Largest number of balls of one ball bearing.
    #[arg(long, env = "ROTORDIAG_MAX_BALLS_PER_BEARING", default_value_t = 64)]
    pub max_balls_per_bearing: u32,
    /// Wall-clock time a job may run, s: a longer job is stopped and failed, and a job whose
    /// estimated cost is over it is refused at submission.
    #[arg(long, env = "ROTORDIAG_MAX_JOB_SECONDS", default_value_t = 600.0)]
    pub max_job_seconds: f64,
    /// Largest number of speeds of one cascade.
    #[arg(long, env = "ROTORDIAG_MAX_CASCADE_POINTS", default_value_t = 200)]
    pub max_cascade_points: usize,
    /// Requests to /v1/* handled at once; more are answered 503 with Retry-After.
    #[arg(long, env = "ROTORDIAG_MAX_CONCURRENT_REQUESTS", default_value_t = 64)]
    pub max_concurrent_requests: usize,
    /// Of those, the most one client holds at once (a client is its bearer token, or without
    /// one its address); more are answered 503 with Retry-After (default: half of
    /// --max-concurrent-requests).
    #[arg(long, env = "ROTORDIAG_MAX_REQUESTS_PER_CLIENT")]
    pub max_requests_per_client: Option<usize>,
    /// Largest number of samples of an uploaded signal.
    #[arg(
        long,
        env = "ROTORDIAG_MAX_SIGNAL_SAMPLES",
        default_value_t = 4_000_000
    )]
    pub max_signal_samples: usize,
    /// Time a request body may send nothing, s, from the first read and between chunks; a
    /// body that stalls longer is answered 408 and its connection closed.
    #[arg(long, env = "ROTORDIAG_BODY_READ_TIMEOUT", default_value_t = 10.0)]
    pub body_read_timeout: f64,
    /// Time after which a request is answered 408, s.
    #[arg(long, env = "ROTORDIAG_REQUEST_TIMEOUT", default_value_t = 60.0)]
    pub request_timeout: f64,
    /// Time a connection may take to send a request's header, s, counted from when it opens
    /// and from each answer on a kept-alive connection (so also the keep-alive idle timeout).
    #[arg(long, env = "ROTORDIAG_HEADER_READ_TIMEOUT", default_value_t = 10.0)]
    pub header_read_timeout: f64,
    /// Connections served at once; one more is answered 503 and closed. The open-file limit
    /// is raised to fit them where the hard limit allows.
    #[arg(long, env = "ROTORDIAG_MAX_CONNECTIONS", default_value_t = 10_000)]
    pub max_connections: usize,
    /// Longest `?wait=` a simulation request may ask for, s.
    #[arg(long, env = "ROTORDIAG_MAX_WAIT", default_value_t = 30.0)]
    pub max_wait: f64,
    /// Time running jobs get to stop on shutdown, s.
    #[arg(long, env = "ROTORDIAG_SHUTDOWN_GRACE", default_value_t = 10.0)]
    pub shutdown_grace: f64,
    /// Log format.
    #[arg(long, env = "ROTORDIAG_LOG_FORMAT", value_enum, default_value_t = LogFormat::Text)]
    pub log_format: LogFormat,
    /// A file of bearer tokens, one per line; with tokens, `/v1/*` needs one.
    #[arg(long, env = "ROTORDIAG_AUTH_TOKENS_FILE")]
    pub auth_tokens_file: Option<PathBuf>,
    /// Bearer tokens, comma-separated (beside or instead of the file).
    #[arg(long, env = "ROTORDIAG_AUTH_TOKENS", hide_env_values = true)]
    pub auth_tokens: Option<String>,
    /// A bearer token for `/metrics` alone (a scraper's, which opens nothing under `/v1`). With
    /// it, or with API tokens, `/metrics` needs a token: this one or any API token.
    #[arg(long, env = "ROTORDIAG_METRICS_TOKEN", hide_env_values = true)]
    pub metrics_token: Option<String>,
    /// Origins allowed to call from a browser, comma-separated, `*` for any; none by default.
    #[arg(long, env = "ROTORDIAG_CORS_ORIGINS")]
    pub cors_origins: Option<String>,
    /// Days an ended job (and its result) is kept before it is removed.
    #[arg(long, env = "ROTORDIAG_RETENTION_DAYS", default_value_t = 30.0)]
    pub retention_days: f64,
    /// Ended jobs kept at most; past that the oldest are removed.
    #[arg(long, env = "ROTORDIAG_RETENTION_JOBS", default_value_t = 10_000)]
    pub retention_jobs: u64,
    /// Rigs in the population a model-based verdict is judged against, a machine's
    /// measurement's or a diagnosis job's (each simulated healthy, rubbing and at every
    /// reference): fewer is faster and coarser.
    #[arg(long, env = "ROTORDIAG_POPULATION_RIGS", default_value_t = crate::assessment::DEFAULT_RIGS,
        value_parser = population_rigs)]
    pub population_rigs: usize,
    /// Machines kept at most (each adds its sensors' series to /metrics).
    #[arg(long, env = "ROTORDIAG_MAX_MACHINES", default_value_t = 1000)]
    pub max_machines: usize,
    /// Measurements one machine keeps at most; past that a measurement is refused (422).
    #[arg(
        long,
        env = "ROTORDIAG_MAX_MEASUREMENTS_PER_MACHINE",
        default_value_t = 100_000
    )]
    pub max_measurements_per_machine: usize,
    /// Days a measurement's raw samples are kept for re-diagnosis and plots; its report stays.
    /// References keep theirs while they are marked.
    #[arg(long, env = "ROTORDIAG_RAW_RETENTION_DAYS", default_value_t = 90.0)]
    pub raw_retention_days: f64,
}

/// `--population-rigs`: 8 to 256.
fn population_rigs(text: &str) -> Result<usize, String> {
    match text.parse::<usize>() {
        Ok(n) if (8..=256).contains(&n) => Ok(n),
        _ => Err(format!("{text:?}: give 8 to 256 rigs")),
    }
}

impl ServiceConfig {
    /// The defaults, listening on `listen` and keeping jobs in `database` (a file path or a
    /// `postgres://` URL).
    pub fn new(listen: SocketAddr, database: impl AsRef<std::ffi::OsStr>) -> Self {
        Self {
            listen,
            database: database.as_ref().to_string_lossy().into_owned(),
            create_database: false,
            replica_name: None,
            lease_seconds: 15.0,
            max_running: None,
            queue_capacity: 64,
            json_body_limit: 4 << 20,
            upload_body_limit: 64 << 20,
            body_bytes_in_flight: 256 << 20,
            max_simulated_seconds: 60.0,
            max_samples_per_channel: 1_000_000,
            max_channels: 32,
            max_job_memory: 1 << 30,
            max_nodes: 200,
            max_degrees_of_freedom: 500,
            max_balls_per_bearing: 64,
            max_job_seconds: 600.0,
            max_cascade_points: 200,
            max_concurrent_requests: 64,
            max_requests_per_client: None,
            body_read_timeout: 10.0,
            max_signal_samples: 4_000_000,
            request_timeout: 60.0,
            header_read_timeout: 10.0,
            max_connections: 10_000,
            max_wait: 30.0,
            shutdown_grace: 10.0,
            log_format: LogFormat::Text,
            auth_tokens_file: None,
            auth_tokens: None,
            metrics_token: None,
            cors_origins: None,
            retention_days: 30.0,
            retention_jobs: 10_000,
            population_rigs: crate::assessment::DEFAULT_RIGS,
            max_machines: 1000,
            max_measurements_per_machine: 100_000,
            raw_retention_days: 90.0,
        }
    }

    /// The store `--database` names, or why it names none: a `postgres://` (or
    /// `postgresql://`) URL, or else a file path for SQLite; any other URL scheme is refused
    /// rather than taken for a file name.
    pub fn store(&self) -> Result<Database, String> {
        let text = self.database.trim();
        if text.is_empty() {
            return Err("--database: give an SQLite file path or a postgres:// URL".to_owned());
        }
        match text.split_once("://") {
            Some(("postgres" | "postgresql", _)) => Ok(Database::Postgres(text.to_owned())),
            Some((scheme, _)) if !scheme.contains('/') => Err(format!(
                "--database: {scheme}:// is not a database this service knows; give an SQLite file path or a postgres:// URL"
            )),
            _ if looks_like_libpq_keywords(text) => Err(format!(
                "--database: {text:?} looks like a PostgreSQL key=value connection string; give it as a URL, postgres://user:password@host:port/database (a file path selects SQLite)"
            )),
            _ => Ok(Database::Sqlite(PathBuf::from(text))),
        }
    }

    /// The lease on running jobs, or why the setting makes none.
    pub fn lease(&self) -> Result<Duration, String> {
        if !(self.lease_seconds >= 0.3 && self.lease_seconds <= 3600.0) {
            return Err(format!(
                "--lease-seconds: must be 0.3 to 3600 s, got {}",
                self.lease_seconds
            ));
        }
        Ok(Duration::from_secs_f64(self.lease_seconds))
    }

    /// The job retention, or why the settings do not make one.
    pub fn retention(&self) -> Result<Retention, String> {
        if !(self.retention_days > 0.0 && self.retention_days.is_finite()) {
            return Err(format!(
                "--retention-days: must be a positive number of days, got {}",
                self.retention_days
            ));
        }
        if self.retention_jobs == 0 {
            return Err("--retention-jobs: must keep at least 1 job, got 0".to_owned());
        }
        Ok(Retention {
            max_age: self.retention_days * 86_400.0,
            max_count: self.retention_jobs,
        })
    }

    /// The limits a request is checked against, from these settings.
    pub fn limits(&self) -> Limits {
        Limits {
            max_nodes: self.max_nodes,
            max_degrees_of_freedom: self.max_degrees_of_freedom,
            max_balls_per_bearing: self.max_balls_per_bearing,
            max_simulated_seconds: self.max_simulated_seconds,
            max_samples_per_channel: self.max_samples_per_channel,
            max_channels: self.max_channels,
            max_job_memory: self.max_job_memory,
            max_job_seconds: self.max_job_seconds,
            max_cascade_points: self.max_cascade_points,
            threads: self.max_running(),
            population_rigs: self.population_rigs,
        }
    }

    pub fn max_running(&self) -> usize {
        self.max_running.unwrap_or_else(|| {
            std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
        })
    }

    /// The wall-clock limit per job, or why the setting does not make one.
    pub fn max_job_time(&self) -> Result<Duration, String> {
        if !(self.max_job_seconds > 0.0 && self.max_job_seconds.is_finite()) {
            return Err(format!(
                "--max-job-seconds: must be a positive number of seconds, got {}",
                self.max_job_seconds
            ));
        }
        Ok(Duration::from_secs_f64(self.max_job_seconds))
    }

    /// The header-read timeout, or why the setting does not make one.
    pub fn header_read_timeout(&self) -> Result<Duration, String> {
        if !(self.header_read_timeout > 0.0 && self.header_read_timeout.is_finite()) {
            return Err(format!(
                "--header-read-timeout: must be a positive number of seconds, got {}",
                self.header_read_timeout
            ));
        }
        Ok(Duration::from_secs_f64(self.header_read_timeout))
    }

    pub fn request_timeout(&self) -> Duration {
        Duration::from_secs_f64(self.request_timeout.max(0.001))
    }

    /// `--body-read-timeout` as a duration (at least a millisecond).
    pub fn body_read_timeout(&self) -> Duration {
        let seconds = self.body_read_timeout;
        let seconds = if seconds.is_finite() && seconds > 0.0 {
            seconds.clamp(0.001, 86_400.0)
        } else {
            10.0
        };
        Duration::from_secs_f64(seconds)
    }

    /// One client's share of the request places: `--max-requests-per-client`, or half of
    /// `--max-concurrent-requests` (at least one).
    pub fn max_requests_per_client(&self) -> usize {
        self.max_requests_per_client
            .unwrap_or(self.max_concurrent_requests / 2)
            .max(1)
    }
}
