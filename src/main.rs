//! `granflow run SPEC --out DIR` and `granflow validate SPEC`.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};

use granflow::job::{self, Control, Status};
use granflow::results;
use granflow::scene::{self, SceneError, Snapshot};
use granflow::service;
use granflow::spec::{Capacity, FieldError, InitialSpec, JobSpec};
use granflow::study;

#[derive(Parser)]
#[command(name = "granflow", version, about = "Event-driven simulator of dense sheared granular flow")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run one job in the foreground and write its result files.
    Run {
        /// Job spec (JSON).
        spec: PathBuf,
        /// Directory for the result files (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// Print no progress on stderr.
        #[arg(long)]
        quiet: bool,
    },
    /// Check a spec and print the derived scene, or every error (exit code 2).
    Validate {
        /// Job spec (JSON).
        spec: PathBuf,
    },
    /// Serve the HTTP and gRPC APIs with the embedded job store (ctrl-c or SIGTERM
    /// stops it; running jobs go back on the queue).
    Serve {
        /// HTTP address to listen on; any address but loopback needs a token.
        #[arg(long, default_value = "127.0.0.1:8080", value_parser = address)]
        http: SocketAddr,
        /// gRPC address to listen on; any address but loopback needs a token.
        #[arg(long, default_value = "127.0.0.1:50051", value_parser = address)]
        grpc: SocketAddr,
        /// File holding the bearer token (else the GRANFLOW_TOKEN environment variable).
        #[arg(long)]
        token_file: Option<PathBuf>,
        /// Data directory of the embedded job store (when no --store is given).
        #[arg(long, default_value = "./granflow-data")]
        data: PathBuf,
        #[command(flatten)]
        store: StoreOptions,
        /// Worker threads running jobs (default: available cores; 0: accept and serve
        /// jobs only, for workers elsewhere on a shared store).
        #[arg(long)]
        workers: Option<usize>,
        #[command(flatten)]
        limits: Limits,
    },
    /// Claim and run jobs of a shared store, with no API (ctrl-c or SIGTERM stops it;
    /// its running jobs go back on the queue).
    Worker {
        #[command(flatten)]
        store: StoreOptions,
        /// Worker threads running jobs (default: available cores).
        #[arg(long)]
        workers: Option<usize>,
        /// Exit once no job of the store is queued or running (a batch of sweeps).
        #[arg(long)]
        exit_when_empty: bool,
        /// With --exit-when-empty: exit only once nothing has been queued or running
        /// for this long (a study submits some cases only when their start ends).
        #[arg(long, value_name = "SECONDS", default_value_t = 0, requires = "exit_when_empty")]
        idle_seconds: u64,
        #[command(flatten)]
        limits: Limits,
    },
    /// Run a study: many jobs on a pool of threads, then a report of them all.
    Study {
        #[command(subcommand)]
        study: StudyKind,
    },
    /// Run a sweep on this machine without a server: one job per point of the
    /// axes' product into OUT/runs/point-NNNN, then OUT/table.csv and OUT/table.json.
    /// Points already run with the same spec are kept, so a stopped sweep goes on.
    Sweep {
        /// The base job spec (JSON).
        spec: PathBuf,
        /// The axes (JSON): {"<field path>": [values] | {"range": [a, b], "points": n}
        /// | {"log": [a, b], "points": n} | {"count": n}, …}.
        axes: PathBuf,
        /// Folder of the runs and the table.
        #[arg(long)]
        out: PathBuf,
        /// Runs at once (default: available cores).
        #[arg(long)]
        jobs: Option<usize>,
        /// Summary fields of the table, comma-separated dotted paths.
        #[arg(long)]
        columns: Option<String>,
    },
    /// Exit 0 when a server answers GET /healthz with 200, else 1 (for container
    /// health checks, where no curl is installed).
    Health {
        /// HTTP address of the server.
        #[arg(long, default_value = "127.0.0.1:8080", value_parser = address)]
        http: SocketAddr,
    },
}

#[derive(Subcommand)]
enum StudyKind {
    /// The paper's cases from its own start (an ordering run, then restarts), and
    /// OUT/README.md with figures and the paper's statements beside ours.
    Paper {
        /// Folder of the report (README.md, figures/); runs go to OUT/runs.
        #[arg(long, default_value = "docs/paper")]
        out: PathBuf,
        #[command(flatten)]
        options: StudyOptions,
    },
    /// The order/melt map: the paper's ordered start swept over shear rate ×
    /// friction × e0 × seed, each point classified from its Q6 series, and
    /// OUT/order-melt.md with the map, the table and the cost.
    OrderMelt {
        /// Folder of the report (order-melt.md, order-melt/map.png); runs go to
        /// OUT/order-melt-runs.
        #[arg(long, default_value = "docs/studies")]
        out: PathBuf,
        #[command(flatten)]
        options: StudyOptions,
    },
    /// A matrix of stiff and extreme cases, and OUT/stability.md: how each ended and
    /// at what cost.
    Stability {
        /// Folder of the report (stability.md); runs go to OUT/stability-runs.
        #[arg(long, default_value = "docs/studies")]
        out: PathBuf,
        #[command(flatten)]
        options: StudyOptions,
    },
}

/// Where the jobs live, and how long a claim holds.
#[derive(Args, Clone)]
struct StoreOptions {
    /// The job store: a data directory (embedded SQLite) or postgres://… (shared by
    /// servers and workers); else GRANFLOW_STORE.
    #[arg(long, value_name = "LOCATION")]
    store: Option<String>,
    /// Seconds a claimed job stays this process's without a heartbeat; a job whose
    /// process died is claimed again after it.
    #[arg(long, value_name = "S", default_value_t = 15.0)]
    lease_seconds: f64,
}

/// Limits of the installation on every job it runs.
#[derive(Args, Clone, Copy)]
struct Limits {
    /// The most particles a job may have.
    #[arg(long, value_name = "N", default_value_t = 2_000_000)]
    max_particles: u64,
    /// Longest wall time of a job in s; a job that names none gets it.
    #[arg(long, value_name = "S")]
    max_job_seconds: Option<f64>,
}

/// What every study takes.
#[derive(Args, Clone)]
struct StudyOptions {
    /// Runs at once (default: available cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// Small cells and short runs: checks the pipeline in seconds, not the physics.
    #[arg(long)]
    quick: bool,
    /// Run nothing: write the report of the runs already made (refused where runs
    /// have a summary but not their series, as in a clone).
    #[arg(long)]
    report_only: bool,
    /// Run only the cases whose names start with this (and the cases they start
    /// from); the report covers every case that has run.
    #[arg(long, value_name = "PREFIX")]
    only: Option<String>,
    /// Run the cases as jobs of this shared store (postgres://…) for its workers,
    /// each after its start, and report their results here; run again, it submits
    /// nothing already there for the same spec. (Not GRANFLOW_STORE, which servers
    /// and workers read: a study runs here unless told.)
    #[arg(long, value_name = "DSN", env = "GRANFLOW_STUDY_STORE")]
    store: Option<String>,
}

/// Exit codes: 0 success, 1 the run failed or was stopped, 2 bad input.
fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Validate { spec } => validate(&spec),
        Command::Run { spec, out, quiet } => run(&spec, &out, quiet),
        Command::Serve { http, grpc, data, store, workers, token_file, limits } => {
            let location = store.store.clone().or_else(|| std::env::var("GRANFLOW_STORE").ok());
            let location = location.unwrap_or_else(|| data.to_string_lossy().into_owned());
            match service_config(&store, workers, limits) {
                Ok(config) => serve([http, grpc], &location, config, token_file.as_deref()),
                Err(code) => code,
            }
        }
        Command::Worker { store, workers, exit_when_empty, idle_seconds, limits } => {
            let Some(location) = store.store.clone().or_else(|| std::env::var("GRANFLOW_STORE").ok()) else {
                eprintln!("a worker needs --store (or GRANFLOW_STORE): a data directory or postgres://…");
                return ExitCode::from(2);
            };
            // the embedded store belongs to one server: a second process on it would
            // queue again the jobs that server is running
            if !location.contains("://") {
                eprintln!("{location}: a worker needs a shared store (postgres://…); the embedded store belongs to one server");
                return ExitCode::from(2);
            }
            match service_config(&store, workers, limits) {
                Ok(config) => worker(&location, config, exit_when_empty.then_some(idle_seconds)),
                Err(code) => code,
            }
        }
        Command::Health { http } => health(http),
        Command::Sweep { spec, axes, out, jobs, columns } => sweep(&spec, &axes, &out, jobs, columns.as_deref()),
        Command::Study { study } => {
            let (plan, out, options) = match study {
                StudyKind::Paper { out, options } => (study::paper::plan(&out, options.quick), out, options),
                StudyKind::OrderMelt { out, options } => (study::order_melt::plan(&out, options.quick), out, options),
                StudyKind::Stability { out, options } => (study::stability::plan(&out, options.quick), out, options),
            };
            match plan {
                Ok(plan) => run_study(&plan, &out, options),
                Err(e) => {
                    eprintln!("{e}");
                    ExitCode::from(2)
                }
            }
        }
    }
}

fn run_study(plan: &study::Plan, out: &Path, options: StudyOptions) -> ExitCode {
    let store = match options.store.as_deref() {
        Some(location) if !location.contains("://") => {
            eprintln!("--store {location}: a study runs on a shared store's workers (postgres://…); without it, here");
            return ExitCode::from(2);
        }
        Some(location) => match open_store(location) {
            Ok(store) => Some(store),
            Err(code) => return code,
        },
        None => None,
    };
    let jobs = options.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let how = study::Conduct { quick: options.quick, report_only: options.report_only, only: options.only };
    let name = study::shared::study_name(plan.name, options.quick);
    let log = |line: &str| eprintln!("{line}");
    let execute = |cases: &[study::Case]| match &store {
        Some(store) => study::shared::run(cases, &plan.runs, &name, store.clone(), &log),
        None => study::run(cases, &plan.runs, jobs, &log),
    };
    match study::conduct(plan, out, &how, &execute) {
        Ok(ended) => {
            let failed = ended.iter().filter(|e| e.is_err()).count();
            eprintln!("report in {} ({failed} of {} cases could not run)", plan.written.display(), ended.len());
            ExitCode::from(u8::from(failed > 0))
        }
        Err(e) => {
            eprintln!("{e}");
            ExitCode::from(1)
        }
    }
}

fn sweep(spec: &Path, axes: &Path, out: &Path, jobs: Option<usize>, columns: Option<&str>) -> ExitCode {
    let columns = match granflow::sweep::columns(columns) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("--columns: {e}");
            return ExitCode::from(2);
        }
    };
    let read = |path: &Path| -> Result<serde_json::Value, ExitCode> {
        let text = std::fs::read_to_string(path).map_err(|e| {
            eprintln!("cannot read {}: {e}", path.display());
            ExitCode::from(2)
        })?;
        serde_json::from_str(&text).map_err(|e| {
            eprintln!("{}: {e}", path.display());
            ExitCode::from(2)
        })
    };
    let (base, axes) = match (read(spec), read(axes)) {
        (Ok(base), Ok(serde_json::Value::Object(axes))) => (base, axes),
        (Ok(_), Ok(_)) => {
            eprintln!("{}: the axes are a JSON object of field paths", axes.display());
            return ExitCode::from(2);
        }
        (Err(code), _) | (_, Err(code)) => return code,
    };
    let jobs = jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let log = |line: &str| eprintln!("{line}");
    match study::sweep::run(&granflow::sweep::SweepSpec { base, axes }, out, jobs, &columns, &log) {
        Ok(done) => {
            eprintln!("table in {} ({} of {} points succeeded)", done.table.display(), done.succeeded, done.points);
            if done.succeeded == done.points {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            }
        }
        Err(study::sweep::LocalSweepError::Invalid(errors)) => {
            print_errors(&errors);
            ExitCode::from(2)
        }
        Err(e) => {
            eprintln!("{e}");
            ExitCode::from(1)
        }
    }
}

/// The service's sizes from the flags, or exit code 2 for a bad one.
fn service_config(store: &StoreOptions, workers: Option<usize>, limits: Limits) -> Result<service::Config, ExitCode> {
    if let Some(limit) = limits.max_job_seconds.filter(|s| !(s.is_finite() && *s > 0.0)) {
        eprintln!("--max-job-seconds {limit}: a number of seconds above 0");
        return Err(ExitCode::from(2));
    }
    if !(store.lease_seconds.is_finite() && (0.5..=3600.0).contains(&store.lease_seconds)) {
        eprintln!("--lease-seconds {}: seconds in [0.5, 3600]", store.lease_seconds);
        return Err(ExitCode::from(2));
    }
    let capacity = Capacity { max_particles: limits.max_particles, max_job_seconds: limits.max_job_seconds };
    let mut config = service::Config {
        capacity,
        lease: std::time::Duration::from_secs_f64(store.lease_seconds),
        ..service::Config::default()
    };
    if let Some(w) = workers {
        // one solver per core is what runs fastest; a thousand threads is already a
        // mistake, and the system refuses threads long before 100,000
        if w > MAX_WORKERS {
            eprintln!("--workers {w}: at most {MAX_WORKERS} (each runs one job on its own thread)");
            return Err(ExitCode::from(2));
        }
        config.workers = w;
    }
    Ok(config)
}

/// An address to listen on or to ask: `IP:port`, or `host:port` with a name the
/// system resolves (`localhost:0`), its IPv4 address first.
fn address(text: &str) -> Result<SocketAddr, String> {
    use std::net::ToSocketAddrs;
    if let Ok(addr) = text.parse() {
        return Ok(addr);
    }
    let all: Vec<SocketAddr> = text.to_socket_addrs().map_err(|e| format!("{text}: not host:port ({e})"))?.collect();
    all.iter().find(|a| a.is_ipv4()).or(all.first()).copied().ok_or_else(|| format!("{text}: resolves to no address"))
}

/// The most worker threads a server or worker process takes.
const MAX_WORKERS: usize = 1024;

/// Opens a store (before any async runtime: PostgreSQL's client blocks).
fn open_store(location: &str) -> Result<Arc<dyn granflow::store::jobs::Store>, ExitCode> {
    granflow::store::open(location).map_err(|e| {
        eprintln!("cannot open the store {}: {e}", granflow::store::redacted(location));
        ExitCode::from(1)
    })
}

/// `exit_when_idle`: the seconds nothing may be queued or running before it exits.
fn worker(location: &str, config: service::Config, exit_when_idle: Option<u64>) -> ExitCode {
    init_logs();
    let store = match open_store(location) {
        Ok(s) => s,
        Err(code) => return code,
    };
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        if let Err(e) = signal_hook::flag::register(signal, Arc::clone(&stop)) {
            eprintln!("cannot catch signal {signal}: {e}");
        }
    }
    let workers = config.workers.max(1);
    let service = service::Service::with_store(store, service::Config { workers, ..config });
    eprintln!("granflow worker: {workers} threads on {}", granflow::store::redacted(location));
    let mut busy_at = std::time::Instant::now();
    while !stop.load(Ordering::Relaxed) {
        std::thread::sleep(std::time::Duration::from_millis(200));
        let Some(idle) = exit_when_idle else { continue };
        if !service.drained().unwrap_or(false) {
            busy_at = std::time::Instant::now();
        } else if busy_at.elapsed().as_secs() >= idle {
            eprintln!("no job queued or running: exiting");
            break;
        }
    }
    service.shutdown();
    ExitCode::SUCCESS
}

/// Job transitions and refused requests, on stderr.
fn init_logs() {
    let terminal = std::io::IsTerminal::is_terminal(&std::io::stderr());
    tracing_subscriber::fmt().with_writer(std::io::stderr).with_target(false).with_ansi(terminal).init();
}

fn serve(addrs: [SocketAddr; 2], location: &str, config: service::Config, token_file: Option<&Path>) -> ExitCode {
    let token = match service::server::token(token_file, std::env::var("GRANFLOW_TOKEN").ok(), &addrs) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::from(2);
        }
    };
    init_logs();
    let store = match open_store(location) {
        Ok(s) => s,
        Err(code) => return code,
    };
    let runtime = match tokio::runtime::Runtime::new() {
        Ok(r) => r,
        Err(e) => {
            eprintln!("cannot start the runtime: {e}");
            return ExitCode::from(1);
        }
    };
    runtime.block_on(async move {
        let [http, grpc] = addrs;
        let (http_listener, grpc_listener) =
            match tokio::try_join!(tokio::net::TcpListener::bind(http), tokio::net::TcpListener::bind(grpc)) {
                Ok(pair) => pair,
                Err(e) => {
                    eprintln!("cannot listen on {http} and {grpc}: {e}");
                    return ExitCode::from(1);
                }
            };
        let service = service::Service::with_store(store, config);
        // the bound addresses (a port of 0 is chosen by the system)
        let bound = |l: &tokio::net::TcpListener, asked: SocketAddr| l.local_addr().unwrap_or(asked);
        let (http, grpc) = (bound(&http_listener, http), bound(&grpc_listener, grpc));
        let auth = if token.is_some() {
            "a bearer token is required"
        } else {
            "no token: loopback only, every client of this machine may call it"
        };
        eprintln!(
            "granflow serving HTTP on http://{http}, gRPC on {grpc} (store {}; {auth})",
            granflow::store::redacted(location)
        );
        let listeners =
            service::server::Listeners { http: http_listener, grpc: grpc_listener, limits: Default::default() };
        let on_signal = async {
            shutdown_signal().await;
            eprintln!("stopping: interrupted jobs go back on the queue");
        };
        match service::server::serve(listeners, service, token, on_signal).await {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("{e}");
                ExitCode::from(1)
            }
        }
    })
}

fn health(addr: SocketAddr) -> ExitCode {
    use std::io::{Read, Write};
    let timeout = std::time::Duration::from_secs(3);
    let answer = (|| -> std::io::Result<String> {
        let mut stream = std::net::TcpStream::connect_timeout(&addr, timeout)?;
        stream.set_read_timeout(Some(timeout))?;
        stream.write_all(format!("GET /healthz HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n").as_bytes())?;
        let mut head = [0u8; 12];
        stream.read_exact(&mut head)?;
        Ok(String::from_utf8_lossy(&head).into_owned())
    })();
    match answer {
        Ok(head) if head.ends_with(" 200") => ExitCode::SUCCESS,
        Ok(head) => {
            eprintln!("{addr}: /healthz answered {head:?}");
            ExitCode::from(1)
        }
        Err(e) => {
            eprintln!("{addr}: {e}");
            ExitCode::from(1)
        }
    }
}

async fn shutdown_signal() {
    let terminate = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    tokio::select! {
        _ = tokio::signal::ctrl_c() => {}
        _ = terminate => {}
    }
}

fn read_spec(path: &Path) -> Result<JobSpec, ExitCode> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        eprintln!("cannot read {}: {e}", path.display());
        ExitCode::from(2)
    })?;
    JobSpec::from_json(&text).map_err(|e| {
        eprintln!("{}: {e}", path.display());
        ExitCode::from(2)
    })
}

fn print_errors(errors: &[FieldError]) {
    eprintln!("invalid spec ({} error{}):", errors.len(), if errors.len() == 1 { "" } else { "s" });
    for e in errors {
        eprintln!("  {e}");
    }
}

/// The snapshot a `restart` start names by path (relative to the spec's folder).
fn restart_state(spec: &JobSpec, spec_path: &Path) -> Result<Option<Snapshot>, String> {
    let InitialSpec::Restart { path: Some(file), .. } = &spec.scene.initial else { return Ok(None) };
    let file = spec_path.parent().unwrap_or(Path::new(".")).join(file);
    results::read_state(&file).map(Some).map_err(|e| format!("scene.initial.path: {e}"))
}

fn validate(path: &Path) -> ExitCode {
    let spec = match read_spec(path) {
        Ok(s) => s,
        Err(code) => return code,
    };
    match scene::derive(&spec, Capacity::default()) {
        Ok(derived) => {
            println!("{}", serde_json::to_string_pretty(&derived).unwrap_or_default());
            ExitCode::SUCCESS
        }
        Err(errors) => {
            print_errors(&errors);
            ExitCode::from(2)
        }
    }
}

/// A bar on a terminal (none when stderr is a file or pipe, or with --quiet).
fn progress_bar(quiet: bool) -> ProgressBar {
    let bar = if quiet { ProgressBar::hidden() } else { ProgressBar::new(1000) };
    bar.set_style(
        ProgressStyle::with_template("{bar:36.cyan/blue} {percent:>3} %  {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// Set by SIGTERM or SIGINT, which cancel the run (it then writes its files as
/// `canceled`); a second one exits at once.
fn cancel_on_signal() -> Arc<AtomicBool> {
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        let registered = signal_hook::flag::register_conditional_shutdown(signal, 1, Arc::clone(&stop))
            .and_then(|_| signal_hook::flag::register(signal, Arc::clone(&stop)));
        if let Err(e) = registered {
            eprintln!("cannot catch signal {signal}: {e}");
        }
    }
    stop
}

fn run(path: &Path, out: &Path, quiet: bool) -> ExitCode {
    let spec = match read_spec(path) {
        Ok(s) => s,
        Err(code) => return code,
    };
    let bar = progress_bar(quiet);
    let stop = cancel_on_signal();
    let mut report = |u: &job::Update| {
        if stop.load(Ordering::Relaxed) {
            return Control::Cancel;
        }
        let p = &u.progress;
        let eta = p.eta_seconds.map_or("?".into(), |s| format!("{s:.0} s"));
        let when = p.t_star.map_or(format!("t = {:.4e} s", p.t), |ts| format!("t* = {ts:.3}"));
        bar.set_position((1000.0 * p.fraction).round() as u64);
        bar.set_message(format!(
            "{when}  {:.3e} events  {:.2e} events/s  ETA {eta}",
            p.events as f64, p.events_per_second
        ));
        Control::Continue
    };
    let restart = match restart_state(&spec, path) {
        Ok(r) => r,
        Err(message) => {
            eprintln!("{message}");
            return ExitCode::from(2);
        }
    };
    let outcome = match job::run(&spec, Capacity::default(), restart.as_ref(), &mut report) {
        Ok(o) => o,
        Err(SceneError::Invalid(errors)) => {
            print_errors(&errors);
            return ExitCode::from(2);
        }
        Err(e) => {
            eprintln!("cannot build the scene: {e}");
            return ExitCode::from(1);
        }
    };
    bar.finish_and_clear();
    let mut outcome = outcome;
    if let Err(e) = results::write_run(out, &mut outcome) {
        eprintln!("cannot write results to {}: {e}", out.display());
        return ExitCode::from(1);
    }
    let s = &outcome.summary;
    eprintln!(
        "{:?}: {} events ({} collisions) in {:.2} s, {:.3e} events/s; energy residual {:.1e}; results in {}",
        s.status,
        s.events,
        s.collisions,
        s.wall_seconds,
        s.events_per_second,
        s.energy.residual,
        out.display()
    );
    if let Some(e) = &s.error {
        eprintln!("failed: {} ({})", e.message, e.code);
    }
    if s.status == Status::Canceled {
        eprintln!("canceled by a signal at t = {:e} s; the files hold the run up to there", s.t);
    }
    if s.status == Status::Succeeded {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}
