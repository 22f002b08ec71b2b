//! Command-line arguments, as parsed; validation happens in each subcommand.

use std::net::IpAddr;
use std::path::PathBuf;

use clap::builder::TypedValueParser as _;
use clap::{Args, Parser, Subcommand, ValueEnum};
use landing_db::DatabaseUrl;
use landing_learn::{ActionFrame, Algo, ObservationMode, Scenario};

#[derive(Parser, Debug)]
#[command(
    name = "landing-lab",
    version,
    about = "Landing Lab: learn to land a quadrotor on a moving UGV"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run the web server: the dashboard and the live view.
    Serve(ServeArgs),
    /// Evaluate a controller over the test speeds of VI-C (or a trajectory file).
    Evaluate(EvaluateArgs),
    /// Print performance figures (run in release mode).
    Bench(BenchArgs),
    /// Train a landing policy (TD3, TD3+ACOACH, MCTD3 or LCS) on the simulator.
    Train(TrainArgs),
    /// The downward camera: render an episode's frames with their true LP boxes.
    Vision(VisionArgs),
    /// Launch a study (a matrix of runs and the test of every policy), serve the dashboard
    /// while it runs, and write its report when it ends.
    Study(StudyArgs),
    /// Run the training runs and evaluations queued in a shared PostgreSQL store, on this
    /// machine, beside any number of other workers (the server may run none itself).
    Worker(WorkerArgs),
}

#[derive(Args, Debug)]
pub struct WorkerArgs {
    /// The shared store: `postgres://USER[:PASSWORD]@HOST[:PORT]/DATABASE` (prefer the
    /// environment variable for a URL with a password).
    #[arg(long, env = "LANDING_LAB_DATABASE", hide_env_values = true)]
    pub database: DatabaseUrl,
    /// Jobs at once on this machine (default: one per core).
    #[arg(long, default_value_t = std::thread::available_parallelism().map_or(1, |n| n.get()), value_parser = clap::value_parser!(u16).range(1..=256).map(usize::from))]
    pub max_jobs: usize,
    /// Seconds a claim lasts without renewal: after this, a job of a worker that died is
    /// taken over by another (renewed every third of it).
    #[arg(long, default_value_t = 30, value_parser = clap::value_parser!(u64).range(3..=3600))]
    pub lease_s: u64,
    /// Seconds between looks for queued jobs while a slot is free.
    #[arg(long, default_value_t = 1.0)]
    pub poll_s: f64,
    /// Store a trainer state (resume point) every this many episodes.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..))]
    pub checkpoint_every: u32,
    /// This worker's name in the claims it writes (default: host name and process id).
    #[arg(long)]
    pub name: Option<String>,
}

#[derive(Args, Debug)]
pub struct StudyArgs {
    #[command(subcommand)]
    pub what: StudyWhat,
}

#[derive(Subcommand, Debug)]
pub enum StudyWhat {
    /// The paper's matrix: td3, td3-acoach, mctd3 and lcs on scenarios A and B, 10 seeds,
    /// 400 episodes, every policy tested at 0, 0.2, 0.5 and 1.0 m/s with 100 trials (the
    /// options below change any of it).
    Paper(StudyRunArgs),
    /// A study described by a JSON file: the body of `POST /api/studies` (matrix, sweep,
    /// tests); the options below override its fields.
    Run {
        /// The study's JSON file.
        #[arg(long)]
        spec: PathBuf,
        #[command(flatten)]
        run: StudyRunArgs,
    },
    /// Resume the studies a stopped server left running (their runs resume from their
    /// last trainer state), serve the dashboard, and exit when they have ended.
    Resume(StudyRunArgs),
}

#[derive(Args, Debug)]
pub struct StudyRunArgs {
    /// The study's name.
    #[arg(long)]
    pub name: Option<String>,
    /// Algorithms, comma-separated (td3, td3-acoach, mctd3, lcs).
    #[arg(long, value_delimiter = ',')]
    pub algos: Option<Vec<String>>,
    /// Training scenarios, comma-separated (a, b).
    #[arg(long, value_delimiter = ',')]
    pub scenarios: Option<Vec<String>>,
    /// Seeds per algorithm, scenario and variant.
    #[arg(long)]
    pub seeds: Option<u32>,
    /// Training episodes of every run.
    #[arg(long)]
    pub episodes: Option<u32>,
    /// Test trials per speed.
    #[arg(long)]
    pub trials: Option<u32>,
    /// What every run is trained with: ground-truth or vision.
    #[arg(long)]
    pub perception: Option<String>,
    /// Write the report as Markdown here when the study ends.
    #[arg(long)]
    pub report_md: Option<PathBuf>,
    /// Write the report as a self-contained HTML file here when the study ends.
    #[arg(long)]
    pub report_html: Option<PathBuf>,
    /// Keep serving the dashboard after the study has ended (stop with Ctrl-C).
    #[arg(long)]
    pub keep_serving: bool,
    #[command(flatten)]
    pub serve: ServeArgs,
}

#[derive(Args, Debug)]
pub struct VisionArgs {
    #[command(subcommand)]
    pub what: VisionWhat,
}

#[derive(Subcommand, Debug)]
pub enum VisionWhat {
    /// Write frames of an episode flown by the PD baseline as PNG (true box drawn) and
    /// their labels as labels.json.
    Render {
        /// The episode's seed (start, UGV motion, wind, ground texture, camera noise).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Directory for the PNG files and labels.json (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// Frames to write, spread over the episode's altitudes from start to landing.
        #[arg(long, default_value_t = 6)]
        frames: usize,
        /// A SimConfig JSON file (scenario B otherwise), e.g. for another camera.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Each camera pixel is drawn as a square of this side in the PNG.
        #[arg(long, default_value_t = 4)]
        scale: u32,
    },
    /// Render a labelled data set (heights 0.2-4 m, tilts, LP partly or not in view) as
    /// grey PNG files and labels.json.
    Dataset {
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long, default_value_t = 200)]
        frames: usize,
        #[arg(long)]
        out: PathBuf,
    },
    /// Train the CNN detector on frames rendered from --seed; writes its checkpoint.
    TrainDetector {
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long, default_value_t = 6000)]
        frames: usize,
        #[arg(long, default_value_t = 8000)]
        steps: usize,
        #[arg(long, default_value_t = 32)]
        batch: usize,
        #[arg(long)]
        out: PathBuf,
    },
    /// Train the depth CNN of IV-A offline on frames rendered from --seed.
    TrainDepth {
        #[arg(long, default_value_t = 2)]
        seed: u64,
        #[arg(long, default_value_t = 6000)]
        frames: usize,
        #[arg(long, default_value_t = 15000)]
        steps: usize,
        #[arg(long, default_value_t = 16)]
        batch: usize,
        /// Train online instead, as IV-A does: one SGD step per frame of PD-flown
        /// scenario-B episodes (the CNN detector's boxes, the true height), until the
        /// error stays under 0.2 m 15 times in a row or --episodes run out.
        #[arg(long)]
        online: bool,
        #[arg(long, default_value_t = 200)]
        episodes: u64,
        #[arg(long)]
        out: PathBuf,
    },
    /// Score detectors and depth estimators on held-out frames (the CNNs, the shipped
    /// ones unless files are given, beside the marker detector and box-size depth).
    Eval {
        #[arg(long)]
        detector: Option<PathBuf>,
        #[arg(long)]
        depth: Option<PathBuf>,
        /// Seed of the test frames (keep it apart from the training seeds).
        #[arg(long, default_value_t = 1000)]
        seed: u64,
        #[arg(long, default_value_t = 1500)]
        frames: usize,
    },
}

#[derive(Args, Debug)]
pub struct ServeArgs {
    /// Address to bind; loopback by default.
    #[arg(long, default_value = "127.0.0.1")]
    pub host: IpAddr,
    /// Port; 0 picks a free one (the chosen address is printed).
    #[arg(long, default_value_t = 8080)]
    pub port: u16,
    /// Directory with the dashboard (index.html, pkg/ with the wasm build).
    #[arg(long, default_value = "web")]
    pub web_dir: PathBuf,
    /// The SQLite database file (created if missing); `--database` names any store.
    #[arg(long, default_value = "data/landing-lab.db")]
    pub db: PathBuf,
    /// The run store as a URL, instead of `--db`: `sqlite://PATH`, or
    /// `postgres://USER[:PASSWORD]@HOST[:PORT]/DATABASE` for a server that several
    /// machines share (migrated at start). Prefer the environment variable for a URL
    /// with a password: a flag shows in `ps`.
    #[arg(long, env = "LANDING_LAB_DATABASE", hide_env_values = true, conflicts_with = "db")]
    pub database: Option<DatabaseUrl>,
    /// When set, every mutating request needs `Authorization: Bearer <token>`. A value
    /// given here shows in `ps`: prefer the environment variable or --token-file.
    #[arg(long, env = "LANDING_LAB_TOKEN", hide_env_values = true)]
    pub token: Option<String>,
    /// Read the token from this file (its first line, surrounding whitespace ignored).
    #[arg(long, conflicts_with = "token")]
    pub token_file: Option<PathBuf>,
    /// Open connections at most (fewer when the open-file limit is lower); when full, the
    /// connection idle longest is closed to make room for a new one.
    #[arg(long, default_value_t = 512)]
    pub max_connections: usize,
    /// Seconds a connection may take to send a request's head; this also closes a
    /// keep-alive connection that waits this long for its next request.
    #[arg(long, default_value_t = 10)]
    pub header_timeout_s: u64,
    /// Seconds without a byte moving either way before an open request's connection is
    /// closed (a client that stops reading or sending); at least 20, since a live stream
    /// sends only every 15 s.
    #[arg(long, default_value_t = 60)]
    pub idle_timeout_s: u64,
    /// Jobs (training runs, evaluations) running at once; default: one per core.
    #[arg(long, default_value_t = std::thread::available_parallelism().map_or(1, |n| n.get()))]
    pub max_jobs: usize,
    /// Save the trainer state (to resume after a restart) every this many episodes.
    #[arg(long, default_value_t = 10)]
    pub checkpoint_every: u32,
}

impl ServeArgs {
    /// The run store: `--database`, else the SQLite file `--db`.
    pub fn store(&self) -> DatabaseUrl {
        self.database.clone().unwrap_or_else(|| DatabaseUrl::Sqlite(self.db.clone()))
    }
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum ControllerKind {
    /// The hand-tuned PD landing controller (the non-learned baseline).
    Pd,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum EndingArg {
    /// Stop 0.2 m above the LP, as in the paper.
    Paper,
    /// Fly to touchdown; rapier contacts decide.
    Contact,
}

#[derive(Args, Debug)]
pub struct EvaluateArgs {
    #[arg(long, value_enum, default_value = "pd")]
    pub controller: ControllerKind,
    /// A policy checkpoint written by `train` (evaluated instead of --controller).
    #[arg(long)]
    pub policy: Option<PathBuf>,
    /// Comma-separated constant UGV speeds in m/s.
    #[arg(long, default_value = "0,0.2,0.5,1.0", conflicts_with = "trajectory")]
    pub speeds: String,
    /// A trajectory file instead of --speeds: a JSON or TOML list of segments, or a `.csv`
    /// log with columns t_s,x_m,y_m,yaw_rad (or time,x,y,yaw) replayed from its first
    /// sample at the UGV's start (origin, heading +x); the UGV stops after the last sample.
    #[arg(long)]
    pub trajectory: Option<PathBuf>,
    /// A named benchmark suite instead of --speeds: `paper` (VI-C's four speeds) or `hard`
    /// (turning, weaving, stop-and-go, 1.5 m/s, reversing, strong gusts, sensor latency).
    #[arg(long, value_parser = suite_parser(), conflicts_with_all = ["trajectory", "speeds"])]
    pub suite: Option<landing_sim::suites::Suite>,
    /// Where the controller's state comes from: `ground-truth` or `vision` (the camera and
    /// the Landing Vision System). Default: what the policy was trained with; for the PD
    /// baseline, ground-truth.
    #[arg(long, value_parser = perception_parser())]
    pub perception: Option<landing_sim::perception::PerceptionMode>,
    /// With vision: a VisionConfig JSON file (which detector, depth and velocity estimator;
    /// e.g. {"detector": "cnn", "depth": "cnn"}); the defaults otherwise.
    #[arg(long)]
    pub vision: Option<PathBuf>,
    /// Episodes per speed (per condition of a suite).
    #[arg(long, default_value_t = 100)]
    pub trials: u32,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// A SimConfig JSON file to start from (defaults otherwise).
    #[arg(long)]
    pub config: Option<PathBuf>,
    #[arg(long, value_enum)]
    pub ending: Option<EndingArg>,
    /// Turn the wind disturbance off.
    #[arg(long)]
    pub no_wind: bool,
    /// Write the report here as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// `--perception`: the names `landing_sim::perception::PerceptionMode` knows.
pub fn perception_parser(
) -> impl clap::builder::TypedValueParser<Value = landing_sim::perception::PerceptionMode> {
    use clap::builder::TypedValueParser;
    use landing_sim::perception::PerceptionMode;
    clap::builder::PossibleValuesParser::new(PerceptionMode::ALL.map(PerceptionMode::as_str))
        .map(|name: String| PerceptionMode::parse(&name).expect("only listed names get here"))
}

/// `--suite`: the names `landing_sim::suites::Suite` knows, listed in `--help`.
fn suite_parser() -> impl clap::builder::TypedValueParser<Value = landing_sim::suites::Suite> {
    use clap::builder::TypedValueParser;
    use landing_sim::suites::Suite;
    clap::builder::PossibleValuesParser::new(Suite::ALL.map(Suite::as_str))
        .map(|name: String| Suite::parse(&name).expect("only listed names get here"))
}

#[derive(Args, Debug)]
pub struct BenchArgs {
    #[command(subcommand)]
    pub what: BenchWhat,
}

#[derive(Subcommand, Debug)]
pub enum BenchWhat {
    /// Read-endpoint latency at a fixed request rate while two training jobs run.
    Api {
        /// Requests per second (open loop: sent on schedule, not after the previous answer).
        #[arg(long, default_value_t = 200)]
        rate: u32,
        #[arg(long, default_value_t = 10)]
        seconds: u32,
        #[arg(long, default_value = "web")]
        web_dir: PathBuf,
        /// The store the server uses (default: a scratch SQLite file).
        #[arg(long)]
        database: Option<DatabaseUrl>,
        /// Train on this many `landing-lab worker` processes instead of in the server
        /// (needs a PostgreSQL `--database`).
        #[arg(long, default_value_t = 0, requires = "database", value_parser = clap::value_parser!(u16).range(0..=16).map(usize::from))]
        workers: usize,
    },
    /// A study's wall time through the job runner (no HTTP) on a throwaway database, and
    /// its split: training, testing, and the job slots left idle.
    Study {
        /// Algorithms, comma-separated (default: the paper's four).
        #[arg(long, value_delimiter = ',', default_value = "td3,td3-acoach,mctd3,lcs")]
        algos: Vec<String>,
        /// Training scenarios, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "a,b")]
        scenarios: Vec<String>,
        #[arg(long, default_value_t = 1)]
        seeds: u32,
        #[arg(long, default_value_t = 400)]
        episodes: u32,
        /// Test trials per speed.
        #[arg(long, default_value_t = 100)]
        trials: u32,
        /// Jobs at once (default: one per core).
        #[arg(long, default_value_t = std::thread::available_parallelism().map_or(1, |n| n.get()))]
        max_jobs: usize,
        /// Drain the study with this many `landing-lab worker` processes (one job each)
        /// instead of the job runner in this process; needs `--database`.
        #[arg(long, requires = "database", value_parser = clap::value_parser!(u16).range(1..=64).map(usize::from))]
        workers: Option<usize>,
        /// Pin worker k to core k (with `--workers`), so that each has one core.
        #[arg(long, requires = "workers")]
        pin: bool,
        /// The PostgreSQL store the workers share (an empty database is best: the study
        /// is deleted with its runs after).
        #[arg(long)]
        database: Option<DatabaseUrl>,
    },
    /// What storing a training episode costs on each store given (alternated, one run), and
    /// reading a run's episodes back: the store's overhead per episode.
    Store {
        /// A store to time (repeat the flag to compare; the password is never printed).
        /// Default: a throwaway SQLite file. Every run and episode it writes is deleted after.
        #[arg(long = "database")]
        databases: Vec<DatabaseUrl>,
        /// Episodes stored per round (each with a 400-step recording, as training writes).
        #[arg(long, default_value_t = 200, value_parser = clap::value_parser!(u32).range(1..=100_000))]
        episodes: u32,
        /// Rounds, alternating the stores.
        #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=100))]
        rounds: u32,
    },
    /// Camera frames rendered per second on one core, at the default size and 640x480.
    Vision {
        /// Frames timed at the default size (fewer at the larger ones).
        #[arg(long, default_value_t = 20_000)]
        frames: u32,
    },
    /// Simulator throughput on one core.
    Sim {
        /// Control steps per measurement.
        #[arg(long, default_value_t = 200_000)]
        steps: u32,
    },
    /// TD3 gradient updates per second (batch 16, 32, 256) and a full training run's wall time.
    Learn {
        /// Updates timed per batch size.
        #[arg(long, default_value_t = 2000)]
        updates: u32,
        /// Episodes of the timed `lcs` run on scenario B (0 skips it).
        #[arg(long, default_value_t = 400)]
        episodes: usize,
        /// Batch sizes to time (each beside its JAX reference where there is one).
        #[arg(long, value_delimiter = ',', default_values_t = [16, 32, 256], value_parser = clap::value_parser!(u32).range(1..=4096))]
        batch_sizes: Vec<u32>,
    },
}

// The values of these arguments are landing-learn's names (`as_str`, serde's), so a
// command line, a config file and the API spell each value alike (a test checks it).

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum AlgoArg {
    Td3,
    Td3Acoach,
    Mctd3,
    Lcs,
}

impl From<AlgoArg> for Algo {
    fn from(a: AlgoArg) -> Self {
        match a {
            AlgoArg::Td3 => Algo::Td3,
            AlgoArg::Td3Acoach => Algo::Td3Acoach,
            AlgoArg::Mctd3 => Algo::Mctd3,
            AlgoArg::Lcs => Algo::Lcs,
        }
    }
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum ScenarioArg {
    A,
    B,
}

impl From<ScenarioArg> for Scenario {
    fn from(s: ScenarioArg) -> Self {
        match s {
            ScenarioArg::A => Scenario::A,
            ScenarioArg::B => Scenario::B,
        }
    }
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum ObservationArg {
    /// The paper's 6-D state.
    Paper,
    /// The 6-D state plus the previous action (9-D). `previous-action` is accepted too.
    #[value(name = "previous_action", alias = "previous-action")]
    PreviousAction,
}

impl From<ObservationArg> for ObservationMode {
    fn from(o: ObservationArg) -> Self {
        match o {
            ObservationArg::Paper => ObservationMode::Paper,
            ObservationArg::PreviousAction => ObservationMode::PreviousAction,
        }
    }
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum ActionFrameArg {
    /// Velocity commands in the world frame (the paper's).
    World,
    /// Velocity commands relative to the LP.
    Platform,
}

impl From<ActionFrameArg> for ActionFrame {
    fn from(f: ActionFrameArg) -> Self {
        match f {
            ActionFrameArg::World => ActionFrame::World,
            ActionFrameArg::Platform => ActionFrame::Platform,
        }
    }
}

#[derive(Args, Debug)]
pub struct TrainArgs {
    /// Algorithm (default: the config file's, else lcs).
    #[arg(long, value_enum)]
    pub algo: Option<AlgoArg>,
    /// Training scenario (default: the config file's, else b).
    #[arg(long, value_enum)]
    pub scenario: Option<ScenarioArg>,
    /// Episodes (default: the config file's, else 400).
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Seed (default: the config file's, else 0).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Output directory: config.json, metrics.jsonl, policy.llp (the last policy),
    /// policy_best.llp (the best policy by validation, once it keeps one) and, with
    /// --save-state, state.bin.
    #[arg(long)]
    pub out: PathBuf,
    /// A TrainConfig JSON file to start from; --algo/--scenario/--episodes/--seed override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// What the agent observes (default: the config file's, else previous_action).
    #[arg(long, value_enum)]
    pub observation: Option<ObservationArg>,
    /// The frame of the velocity commands (default: the config file's, else platform).
    #[arg(long, value_enum)]
    pub action_frame: Option<ActionFrameArg>,
    /// Where the agent's state comes from (default: the config file's, else ground-truth):
    /// `vision` puts the camera and the Landing Vision System between the world and the agent.
    #[arg(long, value_parser = perception_parser())]
    pub perception: Option<landing_sim::perception::PerceptionMode>,
    /// Also write the full trainer state (to resume or inspect).
    #[arg(long)]
    pub save_state: bool,
    /// No progress output (a bar on a terminal, a line every 10 % of the episodes otherwise).
    #[arg(long)]
    pub quiet: bool,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each argument value is the library's name for it: `as_str` and serde's.
    fn same_name<A: ValueEnum, T: From<A> + serde::Serialize>(as_str: impl Fn(T) -> &'static str) {
        for arg in A::value_variants() {
            let clap_name =
                arg.to_possible_value().expect("no hidden values").get_name().to_owned();
            let value = T::from(arg.clone());
            let serde_name = serde_json::to_value(&value).expect("serialises");
            let name = as_str(value);
            assert_eq!((clap_name.as_str(), serde_name.as_str()), (name, Some(name)));
        }
    }

    #[test]
    fn argument_values_are_spelt_as_in_configs_and_the_api() {
        same_name::<AlgoArg, Algo>(Algo::as_str);
        same_name::<ScenarioArg, Scenario>(Scenario::as_str);
        same_name::<ObservationArg, ObservationMode>(ObservationMode::as_str);
        same_name::<ActionFrameArg, ActionFrame>(ActionFrame::as_str);
    }

    #[test]
    fn the_old_observation_spelling_is_still_accepted() {
        for text in ["previous_action", "previous-action"] {
            let cli =
                Cli::try_parse_from(["landing-lab", "train", "--out", "x", "--observation", text])
                    .expect("parses");
            let Command::Train(args) = cli.command else { panic!("not a train command") };
            assert!(matches!(args.observation, Some(ObservationArg::PreviousAction)), "{text}");
        }
    }
}
