//! The planner benchmark (`rgf-planner-bench`) over a folder of problems (`single_*.json`,
//! `seq_*.json`), beside a reference.
//!
//! Modes: singles cold; sequence steps cold; sequence steps warm (step 0 cold, each later step
//! warm-started from the previous answer when it solved). Success = status solved with an
//! independently recomputed max violation ≤ 1e-4 (infeasible kind: success = not solved).
//! Reference results are read from `ipopt_ref.py` output (`.jsonl`) and its `--log` `.tsv`
//! (file and step of each line), produced in the same session.

use crate::chain::ChainModel;
use rgf_planner::controller_kin::ControllerKin;
use rgf_planner::kin::DINOVA_URDF;
use rgf_planner::nlp::GraspNlp;
use rgf_planner::problem::{parse_problems, Problem, Status};
use rgf_planner::sqp::{Solution, Solver, SqpSettings};
use rgf_planner::WarmStart;
use serde_json::{json, Value};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Tolerance for counting an answer as correct.
pub const SUCCESS_TOL: f64 = 1e-4;

/// Benchmark options.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    /// Problem folder.
    pub dir: PathBuf,
    /// Reference cold results (`.jsonl`, with `.tsv` beside it of the same stem).
    pub ref_cold: Option<PathBuf>,
    /// Reference warm results.
    pub ref_warm: Option<PathBuf>,
    /// Best-known objectives (`*_multistart.tsv`).
    pub best: Option<PathBuf>,
    /// Solve each problem this many times, keep the fastest (as the reference's `--repeat`).
    pub repeat: usize,
    /// Write every solution line (with file/step) here.
    pub out: Option<PathBuf>,
    /// Solver settings.
    pub settings: SqpSettings,
}

/// One measured answer.
#[derive(Debug, Clone)]
pub struct Record {
    /// File name.
    pub file: String,
    /// Step in the file.
    pub step: usize,
    /// Kind: nominal, blocked, infeasible, seq_cold, seq_warm, seq0.
    pub kind: String,
    /// Status.
    pub status: Status,
    /// Objective.
    pub objective: f64,
    /// Independently recomputed max violation.
    pub max_violation: f64,
    /// Fastest solve time (µs).
    pub time_us: f64,
    /// SQP iterations.
    pub iterations: u32,
    /// QP solves.
    pub qp_solves: u32,
    /// Clarabel iterations.
    pub qp_iterations: u32,
    /// Allocations inside SQP iterations (counting allocator installed) / inside Clarabel.
    pub allocations: (u64, u64),
}

#[derive(Debug, Clone, Copy)]
struct RefLine {
    solved: bool,
    objective: f64,
    time_us: f64,
}

fn read_reference(jsonl: &Path) -> Result<HashMap<(String, usize), RefLine>, String> {
    let tsv = jsonl.with_extension("tsv");
    let lines = std::fs::read_to_string(jsonl).map_err(|e| format!("{}: {e}", jsonl.display()))?;
    let keys = std::fs::read_to_string(&tsv).map_err(|e| format!("{}: {e}", tsv.display()))?;
    let mut out = HashMap::new();
    for (l, k) in lines
        .lines()
        .filter(|l| l.starts_with('{'))
        .zip(keys.lines())
    {
        let v: Value = serde_json::from_str(l).map_err(|e| e.to_string())?;
        let mut it = k.split('\t');
        let file = it.next().unwrap_or("");
        let file = Path::new(file)
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_default();
        let step: usize = it.next().and_then(|s| s.parse().ok()).unwrap_or(0);
        out.insert(
            (file, step),
            RefLine {
                solved: v["status"] == "solved"
                    && v["max_violation"].as_f64().unwrap_or(1.0) <= SUCCESS_TOL,
                objective: v["objective"].as_f64().unwrap_or(f64::NAN),
                time_us: v["solve_time_us"].as_f64().unwrap_or(f64::NAN),
            },
        );
    }
    Ok(out)
}

fn read_best(path: &Path) -> Result<HashMap<String, f64>, String> {
    let t = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(t.lines()
        .filter_map(|l| {
            let c: Vec<&str> = l.split('\t').collect();
            let f = Path::new(c.first()?)
                .file_name()?
                .to_string_lossy()
                .into_owned();
            let b: f64 = c.get(5)?.parse().ok()?;
            b.is_finite().then_some((f, b))
        })
        .collect())
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let pos = q * (v.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    v[lo] + (v[hi] - v[lo]) * (pos - lo as f64)
}

/// Independent recomputation of the max violation with [`ChainModel`] (not the solver's
/// model).
pub fn independent_violation(checker: &mut ChainModel, p: &Problem, sol: &Solution) -> f64 {
    let Ok(nlp) = GraspNlp::new(p, checker) else {
        return f64::INFINITY;
    };
    let mut x = Vec::with_capacity(nlp.nx);
    for q in &sol.q[1..] {
        x.extend_from_slice(q);
    }
    let mut lin = nlp.alloc_lin();
    nlp.linearize(checker, &x, &mut lin);
    let start = sol.q[0]
        .iter()
        .zip(&p.q_start)
        .fold(0.0f64, |a, (u, v)| a.max((u - v).abs()));
    nlp.max_violation(&x, &lin).0.max(start)
}

struct Runner {
    solver: Solver<ControllerKin>,
    checker: ChainModel,
    repeat: usize,
    out: Vec<String>,
}

impl Runner {
    fn run(
        &mut self,
        p: &Problem,
        warm: Option<&WarmStart>,
        file: &str,
        step: usize,
        kind: &str,
    ) -> (Record, Solution) {
        let mut best: Option<Solution> = None;
        for _ in 0..self.repeat.max(1) {
            let s = self
                .solver
                .solve(p, warm)
                .unwrap_or_else(|e| panic!("{file}[{step}]: {e}"));
            if best.as_ref().is_none_or(|b| s.solve_time < b.solve_time) {
                best = Some(s);
            }
        }
        let s = best.expect("repeat >= 1");
        let mv = independent_violation(&mut self.checker, p, &s);
        let mut line = serde_json::to_value(rgf_planner::solution_line(&s)).expect("serializable");
        line["problem_file"] = json!(file);
        line["step"] = json!(step);
        self.out.push(line.to_string());
        (
            Record {
                file: file.into(),
                step,
                kind: kind.into(),
                status: s.status,
                objective: s.objective,
                max_violation: mv,
                time_us: s.solve_time.as_secs_f64() * 1e6,
                iterations: s.iterations,
                qp_solves: s.qp_solves,
                qp_iterations: s.qp_iterations,
                allocations: (s.iteration_allocations, s.qp_allocations),
            },
            s,
        )
    }
}

/// Runs the benchmark; returns the summary JSON and all records.
pub fn run(opt: &BenchOptions) -> Result<(Value, Vec<Record>), String> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(&opt.dir)
        .map_err(|e| format!("{}: {e}", opt.dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let n = p
                .file_name()
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_default();
            (n.starts_with("single_") || n.starts_with("seq_")) && n.ends_with(".json")
        })
        .collect();
    files.sort();
    let model = ChainModel::from_urdf_str(DINOVA_URDF).map_err(|e| e.to_string())?;
    let mut r = Runner {
        solver: Solver::new(
            ControllerKin::dinova().map_err(|e| e.to_string())?,
            opt.settings.clone(),
        ),
        checker: model,
        repeat: opt.repeat,
        out: Vec::new(),
    };
    let mut recs = Vec::new();
    let bar = rgf_controller::progress::bar("rgf-planner-bench", files.len() as u64, "files");
    for f in &files {
        bar.inc(1);
        let name = f.file_name().expect("file").to_string_lossy().into_owned();
        let text = std::fs::read_to_string(f).map_err(|e| format!("{}: {e}", f.display()))?;
        let (probs, seq) = parse_problems(&text).map_err(|e| format!("{name}: {e}"))?;
        if !seq {
            let v: Value = serde_json::from_str(&text).map_err(|e| e.to_string())?;
            let kind = v["meta"]["kind"].as_str().unwrap_or("nominal").to_string();
            recs.push(r.run(&probs[0], None, &name, 0, &kind).0);
        } else {
            for (k, p) in probs.iter().enumerate() {
                let kind = if k == 0 { "seq0" } else { "seq_cold" };
                recs.push(r.run(p, None, &name, k, kind).0);
            }
            let mut warm: Option<WarmStart> = None;
            for (k, p) in probs.iter().enumerate() {
                if k == 0 {
                    let (_, s) = r.run(p, None, &name, k, "seq0_warm_run");
                    warm = (s.status == Status::Solved).then_some(s.warm);
                    continue;
                }
                let (rec, s) = r.run(p, warm.as_ref(), &name, k, "seq_warm");
                warm = (s.status == Status::Solved).then_some(s.warm);
                recs.push(rec);
            }
        }
    }
    bar.finish_and_clear();
    if let Some(o) = &opt.out {
        std::fs::write(o, r.out.join("\n") + "\n").map_err(|e| format!("{}: {e}", o.display()))?;
    }
    let ref_cold = opt.ref_cold.as_deref().map(read_reference).transpose()?;
    let ref_warm = opt.ref_warm.as_deref().map(read_reference).transpose()?;
    let best = opt.best.as_deref().map(read_best).transpose()?;
    let mut kinds = serde_json::Map::new();
    let mut wrong = 0;
    for kind in [
        "nominal",
        "blocked",
        "infeasible",
        "seq0",
        "seq_cold",
        "seq_warm",
    ] {
        let rs: Vec<&Record> = recs.iter().filter(|r| r.kind == kind).collect();
        if rs.is_empty() {
            continue;
        }
        let infeasible_kind = kind == "infeasible";
        let ok = |r: &Record| {
            if infeasible_kind {
                r.status != Status::Solved
            } else {
                r.status == Status::Solved && r.max_violation <= SUCCESS_TOL
            }
        };
        wrong += rs
            .iter()
            .filter(|r| r.status == Status::Solved && r.max_violation > SUCCESS_TOL)
            .count();
        let succ = rs.iter().filter(|r| ok(r)).count();
        let mut t: Vec<f64> = rs.iter().map(|r| r.time_us / 1e3).collect();
        let mut it: Vec<f64> = rs.iter().map(|r| r.iterations as f64).collect();
        let reference = if kind == "seq_warm" {
            &ref_warm
        } else {
            &ref_cold
        };
        let mut entry = json!({
            "n": rs.len(),
            "success": succ as f64 / rs.len() as f64,
            "median_ms": quantile(&mut t.clone(), 0.5),
            "p95_ms": quantile(&mut t, 0.95),
            "max_ms": rs.iter().map(|r| r.time_us / 1e3).fold(0.0, f64::max),
            "median_iterations": quantile(&mut it, 0.5),
            "median_qp_solves": quantile(&mut rs.iter().map(|r| r.qp_solves as f64).collect::<Vec<_>>(), 0.5),
            "median_clarabel_iterations": quantile(&mut rs.iter().map(|r| r.qp_iterations as f64).collect::<Vec<_>>(), 0.5),
            "us_per_qp_median": quantile(&mut rs.iter().map(|r| r.time_us / r.qp_solves.max(1) as f64).collect::<Vec<_>>(), 0.5),
            "allocations_in_iterations_max": rs.iter().map(|r| r.allocations.0 - r.allocations.1).max().unwrap_or(0),
            "allocations_in_clarabel_per_qp_max": rs.iter().map(|r| r.allocations.1 as f64 / r.qp_solves.max(1) as f64).fold(0.0, f64::max),
            "statuses": rs.iter().fold(HashMap::<String, usize>::new(), |mut m, r| {
                *m.entry(format!("{:?}", r.status).to_lowercase()).or_default() += 1;
                m
            }),
        });
        if let Some(rf) = reference {
            let pairs: Vec<(&Record, RefLine)> = rs
                .iter()
                .filter_map(|r| rf.get(&(r.file.clone(), r.step)).map(|l| (*r, *l)))
                .collect();
            let mut ratios: Vec<f64> = pairs
                .iter()
                .filter(|(r, l)| ok(r) && l.solved && !infeasible_kind)
                .map(|(r, l)| r.objective / l.objective)
                .collect();
            let mut rt: Vec<f64> = pairs.iter().map(|(_, l)| l.time_us / 1e3).collect();
            let ref_success = pairs
                .iter()
                .filter(|(_, l)| l.solved != infeasible_kind)
                .count();
            let rmed = quantile(&mut rt.clone(), 0.5);
            let rp95 = quantile(&mut rt, 0.95);
            let e = entry.as_object_mut().expect("object");
            e.insert("ref_n".into(), json!(pairs.len()));
            e.insert(
                "ref_success".into(),
                json!(ref_success as f64 / pairs.len().max(1) as f64),
            );
            e.insert("ref_median_ms".into(), json!(rmed));
            e.insert("ref_p95_ms".into(), json!(rp95));
            e.insert(
                "time_ratio_median".into(),
                json!(quantile(&mut t.clone(), 0.5) / rmed),
            );
            if !ratios.is_empty() {
                e.insert(
                    "median_objective_ratio".into(),
                    json!(quantile(&mut ratios.clone(), 0.5)),
                );
                e.insert(
                    "max_objective_ratio".into(),
                    json!(ratios.iter().cloned().fold(0.0, f64::max)),
                );
                e.insert(
                    "objective_ratio_within_1pct".into(),
                    json!(ratios.iter().filter(|x| **x <= 1.01).count()),
                );
                e.insert("n_both_solved".into(), json!(ratios.len()));
                let _ = &mut ratios;
            }
        }
        if let (Some(b), true) = (&best, kind == "nominal" || kind == "blocked") {
            let within = rs
                .iter()
                .filter(|r| ok(r) && b.get(&r.file).is_some_and(|bo| r.objective <= bo * 1.01))
                .count();
            let known = rs.iter().filter(|r| b.contains_key(&r.file)).count();
            let e = entry.as_object_mut().expect("object");
            e.insert("within_1pct_of_best_known".into(), json!(within));
            e.insert("n_best_known".into(), json!(known));
        }
        kinds.insert(kind.into(), entry);
    }
    let summary = json!({
        "format": "rgf-planner-bench/1",
        "dir": opt.dir.display().to_string(),
        "repeat": opt.repeat,
        "kinds": kinds,
        "wrong_answers": wrong,
        "success_tolerance": SUCCESS_TOL,
    });
    Ok((summary, recs))
}
