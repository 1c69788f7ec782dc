//! The command line: subcommands that call the same core as the service.

mod client;
mod healthcheck;

use std::collections::BTreeMap;
use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use clap::{Args, Parser, Subcommand};

use crate::api::{ServiceConfig, init_logging, openapi_json, start};
use crate::app::diagnose::{
    Diagnosed, MachineDiagnosis, SignalDiagnosis, Tach, diagnose_against_machine_model,
    diagnose_signal, model_diagnosis,
};
use crate::app::limits::{Limits, SystemSource};
use crate::app::simulate::{Simulation, simulate};
use crate::app::sweep::{Sweep, sweep};
use crate::assessment::{MAX_REFERENCES, PopulationSettings, Reference, SensorRecord};
use crate::model::{PRESET_NAMES, RotorSystem, preset, preset_json};
use crate::plot::{
    AmplitudeScale, CascadeStyle, PlotError, PlotKind, PlotOptions, plot_cascade, plot_diagnosis,
    plot_simulation,
};
use crate::signal::readers::{Format, ReadOptions, Signal, read_recording_file, read_signal};
use crate::simulation::{
    CascadeRequest, CascadeResult, Channel, Direction, Progress, SimulationRequest,
    SimulationResult, SolverSettings, SpeedSweep, Start,
};
use crate::solver::Method;

/// Rub-impact diagnosis for dual-rotor machines.
#[derive(Debug, Parser)]
#[command(name = "rotordiag", version, about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Print a preset rotor system as JSON (edit it and pass it back with --system).
    Preset {
        /// The preset's name.
        #[arg(value_parser = clap::builder::PossibleValuesParser::new(PRESET_NAMES))]
        name: String,
    },
    /// Simulate a rotor system at fixed speeds and print the result as JSON.
    Simulate(SimulateArgs),
    /// Simulate a rotor system over a range of speeds, in parallel, and print the spectrum
    /// cascade as JSON.
    Cascade(CascadeArgs),
    /// Diagnose a measured signal (CSV, WAV, JSON, TDMS, MAT or UFF), a run-up as one, and
    /// print the report as JSON.
    Diagnose(DiagnoseArgs),
    /// Draw a saved result (the JSON that simulate or cascade printed, or a job's result) as SVG.
    Plot(PlotFileArgs),
    /// Run the HTTP service.
    Serve(ServiceConfig),
    /// The machines of a running service: list, create, show, delete, measure, references,
    /// health (through its HTTP API).
    Machine {
        #[command(flatten)]
        connection: client::Connection,
        #[command(subcommand)]
        command: client::MachineCommand,
    },
    /// Check that a running service answers /healthz (for container health checks).
    Healthcheck {
        /// The address the service listens on (0.0.0.0 means this host).
        #[arg(long, env = "ROTORDIAG_LISTEN", default_value = "127.0.0.1:8080")]
        listen: std::net::SocketAddr,
        /// Seconds to wait for the answer.
        #[arg(long, default_value_t = 3.0, allow_negative_numbers = true)]
        timeout: f64,
    },
    /// Write the OpenAPI document (to stdout, or to FILE).
    Openapi {
        /// Where to write it, for example openapi/openapi.json.
        file: Option<PathBuf>,
    },
}

#[derive(Debug, Clone, Args)]
pub struct DiagnoseArgs {
    /// The signal file: CSV, WAV, JSON, TDMS, MAT or UFF (by extension, else by content).
    pub file: PathBuf,
    /// The sample rate, Hz, when the file carries none.
    #[arg(long, allow_negative_numbers = true)]
    pub sample_rate: Option<f64>,
    /// Nominal LP speed N1, rpm; refined on the spectrum. Without speeds they are estimated.
    #[arg(long, requires = "n2_rpm", allow_negative_numbers = true)]
    pub n1_rpm: Option<f64>,
    /// Nominal HP speed N2, rpm.
    #[arg(long, requires = "n1_rpm", allow_negative_numbers = true)]
    pub n2_rpm: Option<f64>,
    /// How far from nominal a speed may be refined, as a fraction of it.
    #[arg(long, default_value_t = crate::diagnosis::DEFAULT_SPEED_WINDOW, allow_negative_numbers = true)]
    pub speed_window: f64,
    /// A healthy measurement to judge against, as FILE or FILE@N1_RPM:N2_RPM. Without --node,
    /// one, at the same speeds (the D index). With --node, repeatable: healthy references of
    /// the machine at their own speeds (estimated from the file without @), at most 8.
    #[arg(long, value_parser = parse_baseline)]
    pub baseline: Vec<BaselineArg>,
    /// Highest |m| and |n| of a combination line m·N1 + n·N2.
    #[arg(long, default_value_t = crate::diagnosis::DEFAULT_MAX_ORDER, allow_negative_numbers = true)]
    pub max_order: u32,
    /// The channel: a CSV column name, or an index counting value columns (or WAV channels)
    /// from 0.
    #[arg(long)]
    pub channel: Option<String>,
    /// The LP tachometer channel (pulse train), by name as --channel: the speeds come from it
    /// and --tach-hp.
    #[arg(long, requires = "tach_hp", conflicts_with_all = ["node", "channel_at", "baseline", "n1_rpm"])]
    pub tach_lp: Option<String>,
    /// The HP tachometer channel.
    #[arg(long, requires = "tach_lp")]
    pub tach_hp: Option<String>,
    /// Pulses per revolution of the tach channels.
    #[arg(long, default_value_t = 1)]
    pub tach_ppr: u32,
    /// Treat the record as a run-up (or coast-down) even if its speeds vary by less than the
    /// speed window: the verdict per window of speed (`runup` in the report).
    #[arg(long, conflicts_with_all = ["node", "channel_at", "baseline"])]
    pub runup: bool,
    /// The finest frequency resolution needed, Hz: shorter signals are refused.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub resolution: f64,
    /// The most samples a signal may have.
    #[arg(long, default_value_t = crate::signal::readers::DEFAULT_MAX_SAMPLES, allow_negative_numbers = true)]
    pub max_samples: usize,
    /// The machine as a preset: its ball bearings' VC lines are labelled and, with --node,
    /// the verdict is judged against its simulated family.
    #[arg(long, conflicts_with = "system",
          value_parser = clap::builder::PossibleValuesParser::new(PRESET_NAMES))]
    pub preset: Option<String>,
    /// The machine as a rotor system (JSON file), with its declared uncertainty.
    #[arg(long)]
    pub system: Option<PathBuf>,
    // The help says how many rigs the verdict simulates, from the population's default.
    #[arg(long, allow_negative_numbers = true, help = node_help())]
    pub node: Option<u32>,
    /// A sensor of the record and its column, as SENSOR=COLUMN (`7x=probe_a`, `5y=2`; the
    /// column by header or by index from 0). Repeatable: every sensor is judged together
    /// against the machine (the first stands for --node and --direction), and each alone;
    /// the references are read at the same columns.
    #[arg(long = "channel-at", value_parser = parse_channel_at, conflicts_with_all = ["node", "channel"])]
    pub channel_at: Vec<(Channel, String)>,
    /// The direction measured at --node.
    #[arg(long, default_value = "y", value_parser = ["x", "y"])]
    pub direction: String,
    #[command(flatten)]
    pub plot: PlotArgs,
}

/// `diagnose --node`'s help: what the verdict simulates, with the population's own size.
fn node_help() -> String {
    let rigs = crate::assessment::DEFAULT_RIGS;
    format!(
        "The node the signal was measured at: judge the verdict against the machine's physics ({rigs} rigs of its family simulated healthy and rubbing at the measured speeds, half as many again near the references when there are any)"
    )
}

/// The rotor system of a run: a preset or a file.
#[derive(Debug, Args)]
pub struct SystemArgs {
    /// A preset rotor system.
    #[arg(long, conflicts_with = "system", required_unless_present = "system",
          value_parser = clap::builder::PossibleValuesParser::new(PRESET_NAMES))]
    pub preset: Option<String>,
    /// A rotor system as a JSON file.
    #[arg(long)]
    pub system: Option<PathBuf>,
}

impl SystemArgs {
    /// The system, as the use cases take it.
    fn load(&self) -> Result<SystemSource, String> {
        load_system(self.preset.as_deref(), self.system.as_ref()).map(SystemSource::from)
    }
}

/// What every simulation at a speed records, and how.
#[derive(Debug, Args)]
pub struct RecordArgs {
    /// A channel to record, as NODE and direction (7y); default x and y of every unbalanced node.
    #[arg(long = "channel")]
    pub channels: Vec<Channel>,
    /// Time simulated and discarded before the record, s.
    #[arg(long, default_value_t = crate::simulation::DEFAULT_TRANSIENT_TIME, allow_negative_numbers = true)]
    pub transient: f64,
    /// Time recorded, s.
    #[arg(long, default_value_t = crate::simulation::DEFAULT_RECORD_TIME, allow_negative_numbers = true)]
    pub record: f64,
    /// Sample rate of the record, Hz.
    #[arg(long, default_value_t = crate::simulation::DEFAULT_SAMPLE_RATE_HZ, allow_negative_numbers = true)]
    pub sample_rate: f64,
    /// Relative tolerance of the adaptive integrator.
    #[arg(long, default_value_t = 1e-6, allow_negative_numbers = true)]
    pub rtol: f64,
    /// Start at the static equilibrium under gravity instead of at rest at X = 0.
    #[arg(long)]
    pub static_start: bool,
}

impl RecordArgs {
    fn start(&self) -> Start {
        if self.static_start {
            Start::StaticEquilibrium
        } else {
            Start::Rest
        }
    }
}

#[derive(Debug, Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub system: SystemArgs,
    /// A rotor's speed, rpm, as ROTOR=RPM; once per rotor (for example lp=2000 hp=3160).
    #[arg(long = "speed", value_parser = parse_speed, required = true)]
    pub speeds: Vec<(String, f64)>,
    #[command(flatten)]
    pub record: RecordArgs,
    /// Use the fixed-step RK4 reference with this step, s, instead of the adaptive integrator.
    #[arg(long, allow_negative_numbers = true)]
    pub rk4_step: Option<f64>,
    /// Include each channel's samples (m) in the output.
    #[arg(long)]
    pub waveform: bool,
    #[command(flatten)]
    pub plot: PlotArgs,
}

#[derive(Debug, Args)]
pub struct CascadeArgs {
    #[command(flatten)]
    pub system: SystemArgs,
    /// The first (LP) rotor's speed range, rpm, as START:STOP (for example 1000:3200).
    #[arg(long, value_parser = parse_range, allow_hyphen_values = true)]
    pub lp_rpm: (f64, f64),
    /// Number of speeds, both ends included.
    #[arg(long, allow_negative_numbers = true)]
    pub steps: usize,
    /// The second (HP) rotor's speed over the first's, κ.
    #[arg(long, allow_negative_numbers = true)]
    pub speed_ratio: f64,
    #[command(flatten)]
    pub record: RecordArgs,
    /// Highest frequency kept, Hz.
    #[arg(long, default_value_t = crate::simulation::DEFAULT_MAX_FREQUENCY_HZ, allow_negative_numbers = true)]
    pub max_frequency: f64,
    /// Worker threads (default: every core).
    #[arg(long, allow_negative_numbers = true)]
    pub threads: Option<usize>,
    #[command(flatten)]
    pub plot: PlotArgs,
}

/// Drawing a result as SVG.
#[derive(Debug, Clone, Args)]
pub struct PlotArgs {
    /// Also draw the result as SVG into this file.
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
    /// What to draw: spectrum, cascade, tracks, orbit or waveform (default: cascade for a
    /// cascade, else spectrum).
    #[arg(long, requires = "plot", value_parser = |s: &str| s.parse::<PlotKind>().map_err(|e| e.to_string()))]
    pub plot_kind: Option<PlotKind>,
    /// The channel drawn, as 7y (an orbit takes the node); default the first recorded.
    #[arg(long, requires = "plot")]
    pub plot_channel: Option<Channel>,
    /// Amplitude axis of a spectrum: linear or log.
    #[arg(long, requires = "plot", default_value = "linear",
          value_parser = |s: &str| s.parse::<AmplitudeScale>().map_err(|e| e.to_string()))]
    pub plot_scale: AmplitudeScale,
    /// A cascade as a waterfall of lines or a heatmap.
    #[arg(long, requires = "plot", default_value = "waterfall",
          value_parser = |s: &str| s.parse::<CascadeStyle>().map_err(|e| e.to_string()))]
    pub plot_style: CascadeStyle,
    /// The cascade point whose spectrum is drawn (from 0; default the middle one).
    #[arg(long, requires = "plot", allow_negative_numbers = true)]
    pub plot_point: Option<usize>,
}

impl PlotArgs {
    fn options(&self) -> PlotOptions {
        PlotOptions {
            channel: self.plot_channel,
            node: None,
            scale: self.plot_scale,
            style: self.plot_style,
            point: self.plot_point,
        }
    }

    /// Draws with `draw` into the file, if one was given.
    fn write(
        &self,
        default: PlotKind,
        draw: impl FnOnce(PlotKind, &PlotOptions) -> Result<String, PlotError>,
    ) -> Result<(), String> {
        let Some(path) = &self.plot else {
            return Ok(());
        };
        let svg = draw(self.plot_kind.unwrap_or(default), &self.options())
            .map_err(|e| format!("--plot: {e}"))?;
        std::fs::write(path, svg).map_err(|e| format!("{}: cannot write: {e}", path.display()))
    }

    /// Whether the drawing needs the samples of a simulation.
    fn needs_samples(&self) -> bool {
        self.plot.is_some()
            && matches!(
                self.plot_kind.unwrap_or(PlotKind::Spectrum),
                PlotKind::Spectrum | PlotKind::Orbit | PlotKind::Waveform
            )
    }
}

#[derive(Debug, Args)]
pub struct PlotFileArgs {
    /// The result: JSON from `rotordiag simulate --waveform` or `rotordiag cascade`.
    pub result: PathBuf,
    /// The rotor system simulated, for the rub clearance on an orbit.
    #[arg(long, conflicts_with = "system",
          value_parser = clap::builder::PossibleValuesParser::new(PRESET_NAMES))]
    pub preset: Option<String>,
    /// The rotor system simulated, as a JSON file.
    #[arg(long)]
    pub system: Option<PathBuf>,
    #[command(flatten)]
    pub plot: PlotArgs,
}

impl PlotFileArgs {
    fn draw(&self) -> Result<(), String> {
        if self.plot.plot.is_none() {
            return Err("give --plot FILE.svg".to_owned());
        }
        let path = &self.result;
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
        let value: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        // A cascade has points; a simulation has channels.
        if value.get("points").is_some() {
            let result: CascadeResult = serde_json::from_value(value)
                .map_err(|e| format!("{}: not a cascade result: {e}", path.display()))?;
            self.plot.write(PlotKind::Cascade, |kind, options| {
                plot_cascade(&result, kind, options)
            })
        } else {
            let result: SimulationResult = serde_json::from_value(value)
                .map_err(|e| format!("{}: not a simulation result: {e}", path.display()))?;
            let system = match (&self.preset, &self.system) {
                (None, None) => None,
                (name, file) => Some(load_system(name.as_deref(), file.as_ref())?),
            };
            self.plot.write(PlotKind::Spectrum, |kind, options| {
                plot_simulation(&result, system.as_ref(), kind, options)
            })
        }
    }
}

fn parse_range(text: &str) -> Result<(f64, f64), String> {
    let (start, stop) = text
        .split_once(':')
        .ok_or_else(|| format!("{text:?}: write START:STOP, as 1000:3200"))?;
    let number = |s: &str| {
        s.parse::<f64>()
            .map_err(|_| format!("{text:?}: {s:?} is not a number of rpm"))
    };
    Ok((number(start)?, number(stop)?))
}

fn parse_speed(text: &str) -> Result<(String, f64), String> {
    let (rotor, rpm) = text
        .split_once('=')
        .ok_or_else(|| format!("{text:?}: write ROTOR=RPM, as lp=2000"))?;
    let rpm: f64 = rpm
        .parse()
        .map_err(|_| format!("{text:?}: {rpm:?} is not a number of rpm"))?;
    Ok((rotor.to_owned(), rpm))
}

/// Runs a parsed command; the error is what goes to stderr.
pub fn run(cli: Cli) -> Result<(), String> {
    match cli.command {
        Command::Preset { name } => {
            let json = preset_json(&name).ok_or_else(|| format!("no preset named {name}"))?;
            write_stdout(json)
        }
        Command::Simulate(args) => {
            let mut request = args.request()?;
            request.include_waveforms |= args.plot.needs_samples();
            let simulation =
                Simulation::checked(args.system.load()?, request, &Limits::unbounded(1))
                    .map_err(|e| e.to_string())?;
            let cancel = AtomicBool::new(false);
            let mut result = simulate(
                &simulation,
                Progress {
                    report: &mut |_| {},
                    cancel: &cancel,
                },
            )
            .map_err(|e| e.to_string())?;
            let system = simulation.system;
            args.plot.write(PlotKind::Spectrum, |kind, options| {
                plot_simulation(&result, Some(&system), kind, options)
            })?;
            if !args.waveform {
                for channel in &mut result.channels {
                    channel.samples = None;
                }
            }
            print_json(&result)
        }
        Command::Cascade(args) => {
            let threads = args.threads.unwrap_or_else(available_cores);
            if threads == 0 {
                return Err("--threads: must be at least 1".to_owned());
            }
            let limits = Limits::unbounded(threads);
            let run = Sweep::checked(args.system.load()?, args.request(), &limits)
                .map_err(|e| e.to_string())?;
            let cancel = AtomicBool::new(false);
            let total = run.speeds();
            // Progress on a terminal only: a log or a pipe wants the JSON alone.
            let terminal = std::io::stderr().is_terminal();
            let mut report = |fraction: f64| {
                if terminal {
                    let done = (fraction * total as f64).round();
                    eprint!("\r{done} of {total} speeds done");
                    if done as usize == total {
                        eprintln!();
                    }
                }
            };
            let result = sweep(
                &run,
                Progress {
                    report: &mut report,
                    cancel: &cancel,
                },
            )
            .map_err(|e| e.to_string())?;
            args.plot.write(PlotKind::Cascade, |kind, options| {
                plot_cascade(&result, kind, options)
            })?;
            print_json(&result)
        }
        Command::Diagnose(args) => {
            let Diagnosed {
                report, spectrum, ..
            } = args.diagnose()?;
            args.plot
                .write(PlotKind::Spectrum, |kind, options| match kind {
                    PlotKind::Spectrum => plot_diagnosis(&report, &spectrum, options.scale),
                    _ => Err(PlotError::WrongResult {
                        kind: kind.as_str(),
                        needs: "a simulation or a cascade",
                        from: "a diagnosis",
                    }),
                })?;
            print_json(&report)
        }
        Command::Plot(args) => args.draw(),
        Command::Serve(config) => serve(config),
        Command::Machine {
            connection,
            command,
        } => client::machine(connection, command),
        Command::Healthcheck { listen, timeout } => healthcheck::check(
            listen,
            std::time::Duration::from_secs_f64(timeout.max(0.001)),
        ),
        Command::Openapi { file } => {
            let json = openapi_json();
            match file {
                Some(path) => std::fs::write(&path, json)
                    .map_err(|e| format!("{}: cannot write: {e}", path.display())),
                None => write_stdout(&json),
            }
        }
    }
}

/// Runs the service until SIGINT or SIGTERM.
fn serve(config: ServiceConfig) -> Result<(), String> {
    init_logging(config.log_format);
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(|e| format!("cannot start the runtime: {e}"))?;
    let served = runtime.block_on(async move { start(config).await?.finished().await });
    // Jobs were given the shutdown grace to stop and were saved back to the queue; a blocking
    // task still computing (a step it cannot leave) must not hold the process.
    runtime.shutdown_timeout(std::time::Duration::from_secs(1));
    served
}

fn print_json(value: &impl serde::Serialize) -> Result<(), String> {
    let json = serde_json::to_string_pretty(value).map_err(|e| e.to_string())?;
    write_stdout(&format!("{json}\n"))
}

/// Writes `text` to stdout. A reader that has gone (`rotordiag openapi | head -c 10`) ends
/// the output quietly: what it did not read was not wanted.
pub(crate) fn write_stdout(text: &str) -> Result<(), String> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(error) if error.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        written => written.map_err(|e| format!("stdout: {e}")),
    }
}

/// Reads a signal file, the format from its name or its bytes.
fn read_signal_file(path: &PathBuf, options: &ReadOptions) -> Result<Signal, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    let format = path
        .to_str()
        .and_then(Format::from_name)
        .unwrap_or_else(|| Format::sniff(&bytes));
    read_signal(&bytes, format, options).map_err(|e| format!("{}: {e}", path.display()))
}

/// A `--channel-at` value: `7x=COLUMN`.
fn parse_channel_at(text: &str) -> Result<(Channel, String), String> {
    let (sensor, column) = text
        .split_once('=')
        .ok_or_else(|| format!("{text:?} is not SENSOR=COLUMN (7x=probe_a)"))?;
    if column.is_empty() {
        return Err(format!("{text:?} names no column after ="));
    }
    Ok((sensor.parse()?, column.to_owned()))
}

/// A `--baseline` value: the file, and the speeds after `@` when given.
#[derive(Debug, Clone, PartialEq)]
pub struct BaselineArg {
    pub path: PathBuf,
    pub speeds_rpm: Option<(f64, f64)>,
}

fn parse_baseline(text: &str) -> Result<BaselineArg, String> {
    let Some((path, speeds)) = text.rsplit_once('@') else {
        return Ok(BaselineArg {
            path: text.into(),
            speeds_rpm: None,
        });
    };
    let pair = speeds.split_once(':').and_then(|(n1, n2)| {
        let (n1, n2) = (
            n1.trim().parse::<f64>().ok()?,
            n2.trim().parse::<f64>().ok()?,
        );
        (n1.is_finite() && n2.is_finite() && n1 > 0.0 && n2 > 0.0).then_some((n1, n2))
    });
    match pair {
        Some(speeds) => Ok(BaselineArg {
            path: path.into(),
            speeds_rpm: Some(speeds),
        }),
        None => Err(format!(
            "{speeds:?} after @ is not N1_RPM:N2_RPM with positive speeds (2000:3160)"
        )),
    }
}

impl DiagnoseArgs {
    fn diagnose(&self) -> Result<Diagnosed, String> {
        let read = ReadOptions {
            sample_rate_hz: self.sample_rate,
            channel: self.channel.clone(),
            resolution_hz: Some(self.resolution),
            max_samples: self.max_samples,
        };
        if let Some(((first, _), _)) = self.channel_at.split_first() {
            let signal = read_signal_file(&self.file, &self.at_column(&read, 0))?;
            return self.diagnose_against_model(signal, *first, &read);
        }
        if let Some(node) = self.node {
            let direction = if self.direction == "x" {
                Direction::X
            } else {
                Direction::Y
            };
            let sensor = Channel { node, direction };
            if self.channel.is_none()
                && let Some(columns) = self.sensor_columns(&read, sensor)?
            {
                let named = DiagnoseArgs {
                    channel_at: columns,
                    ..self.clone()
                };
                return named.diagnose();
            }
            let signal = read_signal_file(&self.file, &read)?;
            return self.diagnose_against_model(signal, sensor, &read);
        }
        let signal = read_signal_file(&self.file, &read)?;
        let baseline = match &self.baseline[..] {
            [] => None,
            [one] if one.speeds_rpm.is_none() => Some(read_signal_file(&one.path, &read)?),
            _ => {
                return Err("--baseline: without --node, one baseline at the measurement's speeds (no @N1:N2); several references at their own speeds need --node and the machine".to_owned());
            }
        };
        let machine = if self.preset.is_some() || self.system.is_some() {
            Some(load_system(self.preset.as_deref(), self.system.as_ref())?)
        } else {
            None
        };
        let request = SignalDiagnosis {
            signal,
            baseline,
            n1_rpm: self.n1_rpm,
            n2_rpm: self.n2_rpm,
            speed_window: self.speed_window,
            max_order: self.max_order,
            machine,
            tach: self.tach(&read)?,
            runup: self.runup,
        };
        diagnose_signal(&request).map_err(|e| e.to_string())
    }

    /// The file's columns as sensors, when it has several and every one is named as a sensor
    /// (`7x`, `7y`, `5y`): each with its column, `sensor` (--node, --direction) first. None
    /// when the columns are not all sensor names.
    fn sensor_columns(
        &self,
        read: &ReadOptions,
        sensor: Channel,
    ) -> Result<Option<Vec<(Channel, String)>>, String> {
        let recording = read_recording_file(&self.file, read).map_err(|e| e.to_string())?;
        let names = recording.names();
        let sensors: Option<Vec<(Channel, String)>> = names
            .iter()
            .map(|name| name.parse::<Channel>().ok().map(|c| (c, name.clone())))
            .collect();
        let Some(mut sensors) = sensors.filter(|s| s.len() > 1) else {
            return Ok(None);
        };
        let Some(at) = sensors.iter().position(|(c, _)| *c == sensor) else {
            return Err(format!(
                "--node {} --direction {}: the file's columns name the sensors {}, not {sensor}; give --channel to read another column",
                sensor.node,
                self.direction,
                names.join(", ")
            ));
        };
        sensors.swap(0, at);
        Ok(Some(sensors))
    }

    /// The record's tach channels, read from its file, when --tach-lp and --tach-hp name them.
    fn tach(&self, read: &ReadOptions) -> Result<Option<Tach>, String> {
        let channel = |name: &String| {
            let at = ReadOptions {
                channel: Some(name.clone()),
                ..read.clone()
            };
            read_signal_file(&self.file, &at)
        };
        match (&self.tach_lp, &self.tach_hp) {
            (Some(lp), Some(hp)) => Ok(Some(Tach {
                lp: channel(lp)?,
                hp: channel(hp)?,
                pulses_per_rev: self.tach_ppr,
            })),
            _ => Ok(None),
        }
    }
}

impl DiagnoseArgs {
    /// The `--baseline` files as references: at their given speeds, or at the measurement's
    /// nominal ones when none are given and the measurement has them.
    fn references(&self, read: &ReadOptions) -> Result<Vec<Reference>, String> {
        if self.baseline.len() > MAX_REFERENCES {
            return Err(format!(
                "--baseline: {} references; a diagnosis takes at most {MAX_REFERENCES}",
                self.baseline.len()
            ));
        }
        self.baseline
            .iter()
            .map(|b| {
                let first = if self.channel_at.is_empty() {
                    read.clone()
                } else {
                    self.at_column(read, 0)
                };
                let signal = read_signal_file(&b.path, &first)?;
                let (n1_rpm, n2_rpm) = b
                    .speeds_rpm
                    .map_or((None, None), |(a, b)| (Some(a), Some(b)));
                Ok(Reference {
                    samples: signal.samples,
                    sample_rate_hz: signal.sample_rate_hz,
                    n1_rpm,
                    n2_rpm,
                    other_channels: self.other_channels(&b.path, read)?,
                })
            })
            .collect()
    }

    /// The read options of `--channel-at` number `k`.
    fn at_column(&self, read: &ReadOptions, k: usize) -> ReadOptions {
        ReadOptions {
            channel: Some(self.channel_at[k].1.clone()),
            ..read.clone()
        }
    }

    /// The other `--channel-at` sensors of `path`, read at their columns.
    fn other_channels(
        &self,
        path: &PathBuf,
        read: &ReadOptions,
    ) -> Result<Vec<SensorRecord>, String> {
        (1..self.channel_at.len())
            .map(|k| {
                let signal = read_signal_file(path, &self.at_column(read, k))?;
                let channel = self.channel_at[k].0;
                Ok(SensorRecord {
                    node: channel.node,
                    direction: channel.direction,
                    samples: signal.samples,
                })
            })
            .collect()
    }

    /// The diagnosis with the verdict from the machine's simulated family.
    fn diagnose_against_model(
        &self,
        signal: Signal,
        sensor: Channel,
        read: &ReadOptions,
    ) -> Result<Diagnosed, String> {
        let system = load_system(self.preset.as_deref(), self.system.as_ref())
            .map_err(|e| format!("--node needs the machine: {e}"))?;
        let request = MachineDiagnosis {
            signal,
            sensor,
            n1_rpm: self.n1_rpm,
            n2_rpm: self.n2_rpm,
            speed_window: self.speed_window,
            max_order: self.max_order,
            references: self.references(read)?,
            other_channels: self.other_channels(&self.file, read)?,
        };
        let diagnosis = model_diagnosis(&system, request).map_err(|e| e.to_string())?;
        let cancel = AtomicBool::new(false);
        diagnose_against_machine_model(
            &system,
            &diagnosis,
            PopulationSettings::default(),
            Progress {
                report: &mut |_| {},
                cancel: &cancel,
            },
        )
        .map_err(|e| e.to_string())
    }
}

/// A preset by name or a rotor system from a JSON file.
fn load_system(preset_name: Option<&str>, path: Option<&PathBuf>) -> Result<RotorSystem, String> {
    match (preset_name, path) {
        (Some(name), _) => preset(name).ok_or_else(|| format!("no preset named {name}")),
        (None, Some(path)) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))
        }
        (None, None) => Err("give --preset NAME or --system FILE".to_owned()),
    }
}

/// Cores this process may use.
fn available_cores() -> usize {
    std::thread::available_parallelism().map_or(1, std::num::NonZero::get)
}

impl CascadeArgs {
    fn request(&self) -> CascadeRequest {
        let (lp_rpm_start, lp_rpm_stop) = self.lp_rpm;
        CascadeRequest {
            speeds: SpeedSweep::Range {
                lp_rpm_start,
                lp_rpm_stop,
                steps: self.steps,
                speed_ratio: self.speed_ratio,
            },
            transient_time: self.record.transient,
            record_time: self.record.record,
            sample_rate_hz: self.record.sample_rate,
            max_frequency_hz: self.max_frequency,
            channels: self.record.channels.clone(),
            start: self.record.start(),
            solver: SolverSettings {
                rtol: self.record.rtol,
                ..SolverSettings::default()
            },
        }
    }
}

impl SimulateArgs {
    fn request(&self) -> Result<SimulationRequest, String> {
        let mut speeds_rpm = BTreeMap::new();
        for (rotor, rpm) in &self.speeds {
            if speeds_rpm.insert(rotor.clone(), *rpm).is_some() {
                return Err(format!("--speed {rotor}: given twice"));
            }
        }
        let mut request = SimulationRequest::at_speeds(speeds_rpm);
        let record = &self.record;
        request.transient_time = record.transient;
        request.record_time = record.record;
        request.sample_rate_hz = record.sample_rate;
        request.channels = record.channels.clone();
        request.solver.rtol = record.rtol;
        request.start = record.start();
        if let Some(step) = self.rk4_step {
            request.solver.method = Method::Rk4;
            request.solver.fixed_step = step;
        }
        request.include_waveforms = self.waveform;
        Ok(request)
    }
}
