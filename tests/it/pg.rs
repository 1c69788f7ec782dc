//! A PostgreSQL cluster owned by the test binary: Debian's server binaries, a fresh data
//! directory under the temp dir, a free loopback port, password authentication over TCP. It
//! starts on first use and stops when the test process ends (its keeper shell reads our end of
//! a pipe, and the pipe closes when we exit, however we exit).
//!
//! Without the server binaries the PostgreSQL tests skip, unless `ROTORDIAG_REQUIRE_POSTGRES`
//! is set (as `.ci/run` sets it): then they fail.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

/// The superuser's password over TCP.
pub const PASSWORD: &str = "rotordiag-test";

/// A running cluster.
pub struct Cluster {
    pub port: u16,
    _keeper: Mutex<Child>,
}

static CLUSTER: OnceLock<Option<Cluster>> = OnceLock::new();

/// Runs `work` on a thread of its own: the synchronous client must not run on an async
/// runtime's thread (it starts a runtime of its own), and tests call it from async tests.
pub fn off_runtime<T: Send>(work: impl FnOnce() -> T + Send) -> T {
    std::thread::scope(|scope| {
        scope
            .spawn(work)
            .join()
            .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
    })
}

/// The cluster, started on first use; None (the tests skip) when the server is not
/// installed and not required.
pub fn cluster() -> Option<&'static Cluster> {
    off_runtime(init)
}

fn init() -> Option<&'static Cluster> {
    CLUSTER
        .get_or_init(|| match server_binaries() {
            Some(bin) => Some(start(&bin)),
            None if std::env::var_os("ROTORDIAG_REQUIRE_POSTGRES").is_some() => panic!(
                "ROTORDIAG_REQUIRE_POSTGRES is set but no PostgreSQL server is installed (apt-get install postgresql)"
            ),
            None => {
                eprintln!("PostgreSQL is not installed: the PostgreSQL tests skip");
                None
            }
        })
        .as_ref()
}

impl Cluster {
    /// The URL of database `name`, as the superuser with `password`.
    pub fn url_with(&self, name: &str, password: &str) -> String {
        format!(
            "postgres://postgres:{password}@127.0.0.1:{}/{name}",
            self.port
        )
    }

    /// The URL of database `name`.
    pub fn url(&self, name: &str) -> String {
        self.url_with(name, PASSWORD)
    }

    /// A database of its own for one test: created when missing, so that the same `name`
    /// (a restarted server's) finds the same data.
    pub fn database(&self, name: &str) -> String {
        off_runtime(|| self.create_database(name))
    }

    fn create_database(&self, name: &str) -> String {
        let name: String = name
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() {
                    c.to_ascii_lowercase()
                } else {
                    '_'
                }
            })
            .collect();
        let name = format!("t_{}", &name[name.len().saturating_sub(50)..]);
        let mut admin = postgres::Client::connect(&self.url("postgres"), postgres::NoTls)
            .expect("the test cluster answers");
        let exists = admin
            .query_opt("SELECT 1 FROM pg_database WHERE datname = $1", &[&name])
            .unwrap()
            .is_some();
        if !exists {
            admin
                .batch_execute(&format!("CREATE DATABASE \"{name}\""))
                .unwrap();
        }
        self.url(&name)
    }
}

/// A fresh database in the cluster, or None when PostgreSQL tests skip.
pub fn database(name: &str) -> Option<String> {
    cluster().map(|c| c.database(name))
}

/// The directory of `initdb` and `postgres`: Debian's newest.
fn server_binaries() -> Option<PathBuf> {
    let mut versions: Vec<PathBuf> = std::fs::read_dir("/usr/lib/postgresql")
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path().join("bin")))
        .filter(|bin| bin.join("initdb").exists() && bin.join("postgres").exists())
        .collect();
    versions.sort();
    versions.pop()
}

/// Whether we are root: the server refuses to run as root, so it runs as `postgres`.
fn as_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
}

/// `program args…`, as the `postgres` user when we are root.
fn command(program: &Path, args: &[&str]) -> Command {
    if as_root() {
        let mut command = Command::new("runuser");
        command
            .args(["-u", "postgres", "--"])
            .arg(program)
            .args(args);
        command
    } else {
        let mut command = Command::new(program);
        command.args(args);
        command
    }
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn start(bin: &Path) -> Cluster {
    let root = std::env::temp_dir().join(format!("rotordiag-pg-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(&root).unwrap();
    let password_file = root.join("password");
    std::fs::write(&password_file, PASSWORD).unwrap();
    if as_root() {
        let status = Command::new("chown")
            .args(["-R", "postgres:postgres"])
            .arg(&root)
            .status()
            .unwrap();
        assert!(status.success(), "chown of the cluster folder");
    }
    let data = root.join("data");
    let (data_arg, password_arg) = (
        data.display().to_string(),
        format!("--pwfile={}", password_file.display()),
    );
    let output = command(
        &bin.join("initdb"),
        &[
            "-D",
            &data_arg,
            "-U",
            "postgres",
            &password_arg,
            "--auth-local=trust",
            "--auth-host=scram-sha-256",
            "--no-sync",
            "-E",
            "UTF8",
            "--locale=C",
        ],
    )
    .output()
    .expect("initdb runs");
    assert!(
        output.status.success(),
        "initdb failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    let port = free_port();
    let keeper = keep(bin, &data, &root, port);
    // The keeper removes the folder once the server has stopped.
    wait_until_ready(port);
    Cluster {
        port,
        _keeper: Mutex::new(keeper),
    }
}

/// Starts the server under a shell that stops it (fast shutdown) when its stdin closes.
fn keep(bin: &Path, data: &Path, socket_dir: &Path, port: u16) -> Child {
    let server = format!(
        "{} -D {} -p {port} -k {} -c listen_addresses=127.0.0.1 -c fsync=off \
         -c synchronous_commit=off -c full_page_writes=off -c max_connections=400 \
         -c shared_buffers=64MB",
        bin.join("postgres").display(),
        data.display(),
        socket_dir.display()
    );
    let script = format!(
        "{server} >{log} 2>&1 & pid=$!; read _; kill -INT $pid; wait $pid; rm -rf {root}",
        log = socket_dir.join("server.log").display(),
        root = socket_dir.display()
    );
    let mut keeper = command(Path::new("/bin/sh"), &["-c", &script])
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .expect("the server's keeper starts");
    // Our end of the pipe stays open for the life of the process (the Child keeps it).
    let _ = keeper.stdin.as_mut().map(|s| s.flush());
    keeper
}

fn wait_until_ready(port: u16) {
    let url = format!("postgres://postgres:{PASSWORD}@127.0.0.1:{port}/postgres");
    let started = Instant::now();
    loop {
        match postgres::Client::connect(&url, postgres::NoTls) {
            Ok(_) => return,
            Err(error) if started.elapsed() > Duration::from_secs(60) => {
                panic!("the test cluster did not start in 60 s: {error}")
            }
            Err(_) => std::thread::sleep(Duration::from_millis(100)),
        }
    }
}
