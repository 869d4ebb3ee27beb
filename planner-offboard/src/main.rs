#![allow(clippy::needless_range_loop)]
use clap::{Parser, Subcommand};
use rgf_controller::config::ConfigErrors;
use rgf_planner::controller_kin::ControllerKin;
use rgf_planner::stdout::print_line;
use rgf_planner::{problem, solution_line, Solver, SqpSettings};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

mod node;

#[derive(Parser)]
#[command(
    name = "rgf-planner",
    about = "RGF grasp planner: grasp NLP by SQP on Clarabel"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run as a ROS 2 node: receding horizon at 10 Hz, subgoals to the controller.
    Node(node::NodeArgs),
    /// Solve one problem or a sequence; one rgf-grasp-solution/1 line per problem.
    Solve {
        /// Problem file (rgf-grasp-problem/1).
        #[arg(long)]
        problem: PathBuf,
        /// Solve every step of a sequence cold (default: warm start from the previous answer).
        #[arg(long)]
        cold: bool,
        /// Robot config (robot.toml naming its URDF); default: the embedded deploy/dinova model.
        #[arg(long)]
        robot: Option<PathBuf>,
    },
    /// Load and validate a planner config and the robot model it is used with; print a
    /// summary or every error with its file and field. Exit 0 only when valid.
    CheckConfig {
        /// The planner config (planner.toml).
        file: PathBuf,
        /// Robot config (robot.toml naming its URDF); default: the one planner.toml's `robot`
        /// names, the one `rgf-planner node` uses.
        #[arg(long)]
        robot: Option<PathBuf>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.cmd {
        Cmd::Node(args) => node::main(&args),
        Cmd::CheckConfig { file, robot } => check_config(&file, robot.as_deref()),
        Cmd::Solve {
            problem,
            cold,
            robot,
        } => {
            let text = match std::fs::read_to_string(&problem) {
                Ok(t) => t,
                Err(e) => {
                    eprintln!("error: {}: {e}", problem.display());
                    return ExitCode::from(2);
                }
            };
            let (probs, _) = match problem::parse_problems(&text) {
                Ok(p) => p,
                Err(e) => {
                    eprintln!("error: {}: {e}", problem.display());
                    return ExitCode::from(2);
                }
            };
            let kin = match robot {
                Some(path) => ControllerKin::load(&path),
                None => ControllerKin::dinova(),
            };
            let kin = match kin {
                Ok(k) => k,
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(2);
                }
            };
            let mut start_kin = kin.clone();
            let mut solver = Solver::new(kin, SqpSettings::default());
            let mut warm = None;
            for (i, p) in probs.iter().enumerate() {
                match rgf_planner::start_check::start_collision(p, &mut start_kin) {
                    Ok(None) => {}
                    Ok(Some(c)) => {
                        eprintln!(
                            "problem {i}: start in collision: {} overlaps obstacles[{}] by {:.3} m; not solved",
                            c.link, c.obstacle, -c.clearance_m
                        );
                        let line = problem::SolutionLine::start_in_collision(c);
                        if let Some(code) = print_line(&line) {
                            return code;
                        }
                        warm = None;
                        continue;
                    }
                    Err(e) => {
                        eprintln!("error: {}: {e}", problem.display());
                        return ExitCode::from(2);
                    }
                }
                match solver.solve(p, if cold { None } else { warm.as_ref() }) {
                    Ok(sol) => {
                        if let Some(code) = print_line(&solution_line(&sol)) {
                            return code;
                        }
                        if sol.status != rgf_planner::Status::Solved {
                            eprintln!(
                                "status {:?}: most violated {} ({:.3e})",
                                sol.status, sol.worst, sol.max_violation
                            );
                        }
                        warm = (sol.status == rgf_planner::Status::Solved).then_some(sol.warm);
                    }
                    Err(e) => {
                        eprintln!("error: {}: {e}", problem.display());
                        return ExitCode::from(2);
                    }
                }
            }
            ExitCode::SUCCESS
        }
    }
}

/// `rgf-planner check-config`: every error of planner.toml and of the robot model, and
/// what planner.toml needs from the model.
fn check_config(file: &Path, robot: Option<&Path>) -> ExitCode {
    let mut errors = ConfigErrors::new();
    // Range errors do not hide the model checks: the config is kept whatever they are.
    let cfg = rgf_planner::config::NodeConfig::load_all(file, &mut errors);
    // The model planner.toml's `robot` names, unless --robot overrides it.
    let Some(model_path) = robot
        .map(Path::to_path_buf)
        .or_else(|| cfg.as_ref().map(|c| c.robot.clone()))
    else {
        return report_errors(file, &errors);
    };
    let model_file = model_path.display().to_string();
    match rgf_controller::model::Model::<9>::load(&model_path) {
        Ok(m) => match ControllerKin::new(m) {
            Ok(k) => {
                if let Some(c) = &cfg {
                    c.check_model(
                        k.model(),
                        &model_file,
                        &mut errors.file(file.display().to_string()),
                    );
                }
            }
            Err(e) => errors
                .file(&model_file)
                .invalid("model.joints", e.to_string()),
        },
        Err(e) => {
            for e in e.into_config_errors() {
                errors.push(e);
            }
        }
    }
    if errors.is_empty() {
        let c = cfg.expect("valid");
        println!("{}: valid (robot model {model_file})", file.display());
        println!(
            "cycle {} Hz · {} waypoints · ee {} · {} collision links · budget {} ms · max_iter {} · namespace /{}",
            c.cycle.rate_hz,
            c.nlp.waypoints,
            c.nlp.ee_frame,
            c.nlp.collision_links.len(),
            c.solver.time_budget_ms,
            c.solver.max_iter,
            c.ros.namespace
        );
        ExitCode::SUCCESS
    } else {
        report_errors(file, &errors)
    }
}

/// Prints every error of `file` and says the planner will not start (exit 2).
fn report_errors(file: &Path, errors: &ConfigErrors) -> ExitCode {
    for e in errors {
        eprintln!("error: {e}");
    }
    eprintln!(
        "{}: {} error(s); the planner will not start",
        file.display(),
        errors.len()
    );
    ExitCode::from(2)
}
