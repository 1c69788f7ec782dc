//! The command line as a client of a running service: `rotordiag machine …` and
//! `rotordiag healthcheck`, through reqwest.

use std::path::PathBuf;
use std::time::Duration;

use clap::{Args, Subcommand};
use reqwest::multipart::{Form, Part};
use serde_json::{Value, json};

/// Where the service is and how to reach it.
#[derive(Debug, Clone, Args)]
pub struct Connection {
    /// The service's base URL (plain HTTP).
    #[arg(
        long,
        env = "ROTORDIAG_URL",
        default_value = "http://127.0.0.1:8080",
        global = true
    )]
    pub url: String,
    /// A bearer token, when the service has tokens.
    #[arg(long, env = "ROTORDIAG_TOKEN", hide_env_values = true, global = true)]
    pub token: Option<String>,
    /// Seconds to wait for an answer (a measurement at a new operating point simulates its
    /// machine's population first).
    #[arg(
        long,
        default_value_t = 120.0,
        global = true,
        allow_negative_numbers = true
    )]
    pub timeout: f64,
}

/// The machines of a running service.
#[derive(Debug, Subcommand)]
pub enum MachineCommand {
    /// List the machines.
    List,
    /// Add a machine.
    Create(CreateArgs),
    /// Show one machine.
    Show { id: String },
    /// Delete a machine and all its measurements.
    Delete { id: String },
    /// Upload a measurement (CSV, WAV or JSON) and print it with its report.
    Measure(MeasureArgs),
    /// List a machine's measurements, newest first.
    Measurements {
        id: String,
        /// Taken at or after, RFC 3339.
        #[arg(long)]
        since: Option<String>,
        /// Taken before, RFC 3339.
        #[arg(long)]
        until: Option<String>,
        /// At most this many.
        #[arg(long)]
        limit: Option<u64>,
    },
    /// Mark a measurement as a healthy reference.
    Reference {
        id: String,
        measurement: String,
        /// Why it is healthy.
        #[arg(long)]
        reason: String,
        /// Mark it although it reads like rub.
        #[arg(long)]
        force: bool,
    },
    /// Unmark a reference.
    Unreference { id: String, measurement: String },
    /// A machine's health (latest verdict and trend per sensor), or the fleet's without ID.
    Health { id: Option<String> },
}

#[derive(Debug, Args)]
pub struct CreateArgs {
    /// A unique, human name.
    #[arg(long)]
    pub name: String,
    /// The rotor system as a preset.
    #[arg(long, conflicts_with = "system", required_unless_present = "system")]
    pub preset: Option<String>,
    /// The rotor system as a JSON file (with its uncertainty).
    #[arg(long)]
    pub system: Option<PathBuf>,
    /// A sensor, NAME:NODE:DIRECTION (`7y:7:y`), repeated for each.
    #[arg(long = "sensor", required = true, value_parser = parse_sensor)]
    pub sensors: Vec<Value>,
    /// A tag, KEY=VALUE, repeated for each.
    #[arg(long = "tag", value_parser = parse_tag)]
    pub tags: Vec<(String, String)>,
}

#[derive(Debug, Args)]
pub struct MeasureArgs {
    /// The machine's id.
    pub id: String,
    /// The signal file.
    pub file: PathBuf,
    /// The sensor's name on the machine.
    #[arg(long)]
    pub sensor: String,
    /// Nominal LP speed, rpm (with --n2-rpm; neither and both are estimated).
    #[arg(long, allow_negative_numbers = true)]
    pub n1_rpm: Option<f64>,
    /// Nominal HP speed, rpm.
    #[arg(long, allow_negative_numbers = true)]
    pub n2_rpm: Option<f64>,
    /// Sample rate, Hz, for a file that carries none (default the sensor's).
    #[arg(long, allow_negative_numbers = true)]
    pub sample_rate_hz: Option<f64>,
    /// When it was taken, RFC 3339 (default now).
    #[arg(long)]
    pub taken_at: Option<String>,
    /// Mark it as a healthy reference.
    #[arg(long)]
    pub reference: bool,
    /// Why it is a healthy reference.
    #[arg(long, requires = "reference")]
    pub reason: Option<String>,
    /// Mark it as a reference although it reads like rub.
    #[arg(long, requires = "reference")]
    pub force: bool,
}

fn parse_sensor(text: &str) -> Result<Value, String> {
    let parts: Vec<&str> = text.split(':').collect();
    let [name, node, direction] = parts.as_slice() else {
        return Err(format!("{text:?} is not NAME:NODE:DIRECTION (7y:7:y)"));
    };
    let node: u32 = node
        .parse()
        .map_err(|_| format!("{text:?}: the node {node:?} is not a number"))?;
    if !matches!(*direction, "x" | "y") {
        return Err(format!(
            "{text:?}: the direction {direction:?} is not x or y"
        ));
    }
    Ok(json!({"name": name, "node": node, "direction": direction}))
}

fn parse_tag(text: &str) -> Result<(String, String), String> {
    text.split_once('=')
        .map(|(k, v)| (k.to_owned(), v.to_owned()))
        .ok_or_else(|| format!("{text:?} is not KEY=VALUE"))
}

/// An HTTP client of the service at `connection`.
struct Service {
    client: reqwest::Client,
    connection: Connection,
}

impl Service {
    fn new(connection: Connection) -> Result<Self, String> {
        let client = reqwest::Client::builder()
            .timeout(Duration::from_secs_f64(connection.timeout.max(0.001)))
            .build()
            .map_err(|e| e.to_string())?;
        Ok(Self { client, connection })
    }

    fn request(&self, method: reqwest::Method, path: &str) -> reqwest::RequestBuilder {
        let url = format!("{}{path}", self.connection.url.trim_end_matches('/'));
        let builder = self.client.request(method, url);
        match &self.connection.token {
            Some(token) => builder.bearer_auth(token),
            None => builder,
        }
    }

    /// Sends `request`; the answer's JSON, or the problem's words as the error.
    async fn send(&self, request: reqwest::RequestBuilder) -> Result<Value, String> {
        let response = request
            .send()
            .await
            .map_err(|e| format!("cannot reach {}: {e}", self.connection.url))?;
        let status = response.status();
        let text = response.text().await.map_err(|e| e.to_string())?;
        let body: Value = serde_json::from_str(&text).unwrap_or(Value::Null);
        if status.is_success() {
            return Ok(body);
        }
        let detail = body["detail"].as_str().unwrap_or(&text);
        Err(format!(
            "{status}: {}",
            in_cli_words(detail, body["field"].as_str())
        ))
    }
}

/// A refusal in the command line's words: the field it names, and the service's `force` and
/// `force_reference` fields as the `--force` that sets them.
fn in_cli_words(detail: &str, field: Option<&str>) -> String {
    match field {
        Some(field @ ("force" | "force_reference")) => {
            let detail = detail.strip_prefix(&format!("{field}: ")).unwrap_or(detail);
            let detail = detail.replace(&format!("Give {field}: true"), "Give --force");
            format!("{detail} (--force)")
        }
        Some(field) => format!("{detail} (field {field})"),
        None => detail.to_owned(),
    }
}

fn runtime() -> Result<tokio::runtime::Runtime, String> {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| e.to_string())
}

/// Runs a machine command and prints its answer as JSON.
pub fn machine(connection: Connection, command: MachineCommand) -> Result<(), String> {
    let service = Service::new(connection)?;
    let answer = runtime()?.block_on(machine_request(&service, command))?;
    if answer.is_null() {
        return Ok(());
    }
    let json = serde_json::to_string_pretty(&answer).expect("JSON prints");
    super::write_stdout(&format!("{json}\n"))
}

async fn machine_request(service: &Service, command: MachineCommand) -> Result<Value, String> {
    use reqwest::Method;
    let machine = |id: &str| format!("/v1/machines/{id}");
    let request = match command {
        MachineCommand::List => service.request(Method::GET, "/v1/machines"),
        MachineCommand::Create(args) => {
            let body = create_body(args)?;
            service.request(Method::POST, "/v1/machines").json(&body)
        }
        MachineCommand::Show { id } => service.request(Method::GET, &machine(&id)),
        MachineCommand::Delete { id } => service.request(Method::DELETE, &machine(&id)),
        MachineCommand::Measure(args) => {
            let path = format!("{}/measurements", machine(&args.id));
            service
                .request(Method::POST, &path)
                .multipart(measure_form(args)?)
        }
        MachineCommand::Measurements {
            id,
            since,
            until,
            limit,
        } => {
            let mut query: Vec<(&str, String)> = Vec::new();
            query.extend(since.map(|s| ("since", s)));
            query.extend(until.map(|u| ("until", u)));
            query.extend(limit.map(|l| ("limit", l.to_string())));
            let path = format!("{}/measurements", machine(&id));
            service.request(Method::GET, &path).query(&query)
        }
        MachineCommand::Reference {
            id,
            measurement,
            reason,
            force,
        } => {
            let path = format!("{}/measurements/{measurement}/reference", machine(&id));
            let body = json!({"reason": reason, "force": force});
            service.request(Method::PUT, &path).json(&body)
        }
        MachineCommand::Unreference { id, measurement } => {
            let path = format!("{}/measurements/{measurement}/reference", machine(&id));
            service.request(Method::DELETE, &path)
        }
        MachineCommand::Health { id: Some(id) } => {
            service.request(Method::GET, &format!("{}/health", machine(&id)))
        }
        MachineCommand::Health { id: None } => service.request(Method::GET, "/v1/machines/health"),
    };
    service.send(request).await
}

fn create_body(args: CreateArgs) -> Result<Value, String> {
    let mut body = json!({
        "name": args.name,
        "sensors": args.sensors,
        "tags": args
            .tags
            .into_iter()
            .map(|(k, v)| (k, Value::String(v)))
            .collect::<serde_json::Map<String, Value>>(),
    });
    if let Some(preset) = args.preset {
        body["preset"] = json!(preset);
    }
    if let Some(path) = args.system {
        let text =
            std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        body["system"] = serde_json::from_str(&text)
            .map_err(|e| format!("{}: not JSON: {e}", path.display()))?;
    }
    Ok(body)
}

fn measure_form(args: MeasureArgs) -> Result<Form, String> {
    let bytes = std::fs::read(&args.file).map_err(|e| format!("{}: {e}", args.file.display()))?;
    let file_name = args
        .file
        .file_name()
        .map_or_else(|| "signal".to_owned(), |n| n.to_string_lossy().into_owned());
    let mut form = Form::new()
        .part("file", Part::bytes(bytes).file_name(file_name))
        .text("sensor", args.sensor);
    let numbers = [
        ("n1_rpm", args.n1_rpm),
        ("n2_rpm", args.n2_rpm),
        ("sample_rate_hz", args.sample_rate_hz),
    ];
    for (name, value) in numbers {
        if let Some(value) = value {
            form = form.text(name, value.to_string());
        }
    }
    if let Some(taken_at) = args.taken_at {
        form = form.text("taken_at", taken_at);
    }
    if args.reference {
        form = form.text("reference", "true");
        if let Some(reason) = args.reason {
            form = form.text("reference_reason", reason);
        }
        if args.force {
            form = form.text("force_reference", "true");
        }
    }
    Ok(form)
}

/// `rotordiag healthcheck`: whether the service at `url` answers `/healthz` with 200 within
/// `timeout`.
pub fn healthcheck(url: &str, timeout: Duration) -> Result<(), String> {
    let service = Service::new(Connection {
        url: url.to_owned(),
        token: None,
        timeout: timeout.as_secs_f64(),
    })?;
    runtime()?
        .block_on(service.send(service.request(reqwest::Method::GET, "/healthz")))
        .map(|_| ())
}
