//! A deterministic fuzz driver for the fuzz bodies of the three crates
//! (`rgf_hal::fuzzing`, `rgf_controller::fuzzing`, `rgf_planner::fuzzing`), runnable on
//! the stable toolchain inside `cargo test` (a fixed number of inputs per target from a
//! seeded ChaCha RNG) and for longer runs (`rgf-fuzz --seconds`).
//!
//! Inputs are mutations of a corpus: the repository's own files (the deploy configs, the
//! URDF, the scenarios, planner problems) and a valid CDR message of each type the nodes
//! read. A mutation stacks 1–6 of: bit flip, byte set, random insert, range delete, range
//! duplicate, splice from another seed, a token from the target's dictionary (TOML, JSON,
//! URDF syntax and extreme numbers), an extreme binary value (NaN, ±∞, ±0, the integer
//! limits, huge lengths). Unlike libFuzzer this is not coverage-guided: it is a regression
//! net that CI can afford, not a replacement for `cargo fuzz run` (same bodies).
//!
//! A finding is a panic in a body (its message and input are kept) or an input taking more
//! than [`SLOW_INPUT`] of the thread's CPU time (a would-be hang; CPU time, not wall time,
//! so that a loaded machine does not make findings).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::cell::Cell;
use std::time::{Duration, Instant};

/// An input taking more CPU time than this is a finding (a would-be hang).
pub const SLOW_INPUT: Duration = Duration::from_secs(2);
/// Inputs are kept at most this long.
const MAX_LEN: usize = 1 << 16;

/// A body with its state (e.g. a live controller).
pub type Body = Box<dyn FnMut(&[u8])>;

/// One fuzz target: its name, its corpus, its dictionary and how to build its body.
pub struct Target {
    /// Name (as the cargo-fuzz target).
    pub name: &'static str,
    /// What it covers.
    pub covers: &'static str,
    /// Seeds.
    pub corpus: Vec<Vec<u8>>,
    /// Tokens the mutator inserts.
    pub dictionary: &'static [&'static str],
    /// Builds the body (its state, e.g. a live controller); rebuilt after a panic.
    pub body: fn() -> Body,
}

impl std::fmt::Debug for Target {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Target")
            .field("name", &self.name)
            .field("corpus", &self.corpus.len())
            .finish()
    }
}

/// A panic or a slow input.
#[derive(Debug, Clone)]
pub struct Finding {
    /// The target.
    pub target: &'static str,
    /// The panic message, or "slow: N s".
    pub message: String,
    /// The input.
    pub input: Vec<u8>,
}

/// What a run did.
#[derive(Debug, Clone, Default)]
pub struct Stats {
    /// Inputs run.
    pub inputs: u64,
    /// Wall time (s).
    pub seconds: f64,
    /// Slowest input (s of CPU time).
    pub slowest_s: f64,
    /// Findings.
    pub findings: Vec<Finding>,
}

/// How long to run.
#[derive(Debug, Clone, Copy)]
pub enum Budget {
    /// This many inputs (deterministic for a seed).
    Inputs(u64),
    /// For this long.
    Time(Duration),
}

const TOML_TOKENS: &[&str] = &[
    "=",
    "[",
    "]",
    "[[",
    "]]",
    "\n",
    "\"",
    "'''",
    "{",
    "}",
    ",",
    ".",
    "#",
    "0",
    "-1",
    "1e309",
    "-1e309",
    "nan",
    "inf",
    "-inf",
    "+0.0",
    "-0.0",
    "1e-320",
    "9223372036854775807",
    "18446744073709551616",
    "true",
    "false",
    "\"\"",
    "[]",
    "{}",
    "0x7f",
    "1979-05-27",
    "[mock]",
    "[operator]",
    "[loop]",
    "[input]",
    "[limits]",
    "[base]",
    "[kinova]",
    "[dingo]",
    "[[robot]]",
    "[[table]]",
    "[[object]]",
    "[[person]]",
    "[solver]",
    "[nlp]",
    "[safety]",
];
const JSON_TOKENS: &[&str] = &[
    "{",
    "}",
    "[",
    "]",
    ":",
    ",",
    "\"",
    "null",
    "true",
    "false",
    "0",
    "-0",
    "1e309",
    "-1e309",
    "1e-320",
    "NaN",
    "[[]]",
    "{}",
    "[]",
    "\"\"",
    "9007199254740993",
    "-9223372036854775809",
    "\"obstacles\"",
    "\"q0\"",
    "\"candidate\"",
    "\"schema\"",
];
const URDF_TOKENS: &[&str] = &[
    "<",
    ">",
    "/>",
    "</",
    "\"",
    "=",
    "<joint",
    "</joint>",
    "<link",
    "</link>",
    "<limit",
    "lower=\"",
    "upper=\"",
    "velocity=\"",
    "effort=\"",
    "type=\"continuous\"",
    "type=\"fixed\"",
    "type=\"prismatic\"",
    "<origin",
    "xyz=\"",
    "rpy=\"",
    "<axis",
    "<parent",
    "<child",
    "link=\"",
    "name=\"",
    "nan",
    "inf",
    "1e309",
    "-0",
    "0 0 0",
    "<!--",
    "-->",
];

/// Every target: the decoders and loaders of the three crates.
pub fn targets() -> Vec<Target> {
    let file = |p: &str| std::fs::read(crate::repo(p)).unwrap_or_else(|e| panic!("{p}: {e}"));
    let puma: Vec<Vec<u8>> = {
        use rgf_hal::puma::codec::{encode, Msg, Value};
        let frames = [
            encode(2, Msg::SpdEn, None),
            encode(3, Msg::SpdSet, Some(Value::Fx16(0x0001_8000))),
            encode(4, Msg::StatusSpd, Some(Value::Fx16(-65536))),
            encode(5, Msg::SpdRef, Some(Value::U8(3))),
        ];
        let mut all = Vec::new();
        for f in frames.into_iter().map(|f| f.expect("seed frame")) {
            all.extend_from_slice(&f.id.to_le_bytes());
            all.push(u8::from(f.extended) | (u8::from(f.rtr) << 1));
            all.push(f.len);
            all.extend_from_slice(&f.data);
        }
        vec![all]
    };
    vec![
        Target {
            name: "puma_decode",
            covers: "the Puma CAN codec (hal::puma::codec::decode/encode)",
            corpus: puma,
            dictionary: &[],
            body: || Box::new(rgf_hal::fuzzing::puma_decode),
        },
        Target {
            name: "deploy_toml",
            covers: "the controller.toml, robot.toml and hal.toml loaders",
            corpus: vec![
                file("deploy/dinova/controller.toml"),
                file("deploy/dinova/robot.toml"),
                file("deploy/dinova/hal.toml"),
            ],
            dictionary: TOML_TOKENS,
            body: || Box::new(rgf_controller::fuzzing::deploy_toml),
        },
        Target {
            name: "urdf_model",
            covers: "the URDF → robot model path (with the deployed robot.toml)",
            corpus: vec![file("deploy/dinova/dingo_kinova.urdf")],
            dictionary: URDF_TOKENS,
            body: || {
                let text = std::fs::read_to_string(crate::repo("deploy/dinova/robot.toml"))
                    .expect("robot.toml");
                let cfg = rgf_controller::config::RobotConfig::from_toml_str(&text, "robot.toml")
                    .expect("deployed robot.toml");
                Box::new(move |d| rgf_controller::fuzzing::urdf_model(&cfg, d))
            },
        },
        Target {
            name: "controller_cdr",
            covers: "the CDR of every message the controller reads (subgoal, obstacles, peer \
                     spheres, joint states, odometry, e-stop, arm fault, heartbeat, Trigger), \
                     through the bridge's conversions into a live controller",
            corpus: rgf_controller::fuzzing::cdr_seeds(),
            dictionary: &[],
            body: || {
                let s = crate::setup();
                let names = rgf_controller::app::arm_joint_names(&s.model);
                let mut q = [0.0; 9];
                q[3..].copy_from_slice(&s.hal.mock.arm.initial_positions);
                let mut c = rgf_controller::fuzzing::ControllerInputs::new(
                    s.controller(),
                    names,
                    s.input_limits(),
                    q,
                );
                Box::new(move |d| c.run(d))
            },
        },
        Target {
            name: "problem_json",
            covers: "the rgf-grasp-problem/1 parser and the start-collision check",
            corpus: vec![
                file("testdata/planner-set/dev/single_000.json"),
                file("testdata/planner-set/dev/single_001.json"),
                file("testdata/planner-set/dev/seq_00.json"),
            ],
            dictionary: JSON_TOKENS,
            body: || {
                let mut kin =
                    rgf_planner::controller_kin::ControllerKin::dinova().expect("embedded model");
                Box::new(move |d| rgf_planner::fuzzing::problem_json(&mut kin, d))
            },
        },
        Target {
            name: "planner_scenario_toml",
            covers: "the planner.toml and scenario loaders",
            corpus: vec![
                file("deploy/dinova/planner.toml"),
                file("deploy/scenarios/deadlock-2.toml"),
                file("deploy/scenarios/human-walk.toml"),
                file("deploy/scenarios/person-before-table.toml"),
            ],
            dictionary: TOML_TOKENS,
            body: || Box::new(rgf_planner::fuzzing::planner_scenario_toml),
        },
        Target {
            name: "planner_cdr",
            covers: "the CDR of the planner node's inputs (pose and grasp candidates, \
                     obstacles, peer spheres) through its own conversions",
            corpus: rgf_planner::fuzzing::planner_seeds(),
            dictionary: &[],
            body: || {
                let cfg = rgf_planner::config::NodeConfig::load(&crate::repo(
                    "deploy/dinova/planner.toml",
                ))
                .expect("deployed planner.toml");
                let mut cycle =
                    rgf_planner::cycle::PlannerCycle::new(&cfg, "robot0", &["robot1".into()])
                        .expect("planner cycle");
                Box::new(move |d| rgf_planner::fuzzing::planner_inputs(&mut cycle, d))
            },
        },
    ]
}

/// Extreme values as little-endian bytes (f64, u32, u64).
fn extreme(rng: &mut ChaCha8Rng) -> Vec<u8> {
    let f = [
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        -0.0,
        f64::MAX,
        f64::MIN_POSITIVE,
        1e300,
        -1e300,
    ];
    let u = [
        0u64,
        1,
        0x7f,
        0xff,
        0xffff,
        0x7fff_ffff,
        0xffff_ffff,
        u64::MAX,
    ];
    match rng.random_range(0..3) {
        0 => f[rng.random_range(0..f.len())].to_le_bytes().to_vec(),
        1 => (u[rng.random_range(0..u.len())] as u32)
            .to_le_bytes()
            .to_vec(),
        _ => u[rng.random_range(0..u.len())].to_le_bytes().to_vec(),
    }
}

/// One mutation of `base` (1–6 stacked operations).
pub fn mutate(rng: &mut ChaCha8Rng, base: &[u8], corpus: &[Vec<u8>], dict: &[&str]) -> Vec<u8> {
    let mut v = base.to_vec();
    for _ in 0..rng.random_range(1..=6) {
        let pos = |rng: &mut ChaCha8Rng, v: &Vec<u8>| rng.random_range(0..=v.len());
        match rng.random_range(0..9) {
            0 if !v.is_empty() => {
                let i = rng.random_range(0..v.len());
                v[i] ^= 1 << rng.random_range(0..8);
            }
            1 if !v.is_empty() => {
                let i = rng.random_range(0..v.len());
                v[i] = rng.random();
            }
            2 => {
                let i = pos(rng, &v);
                let n = rng.random_range(1..=8);
                let bytes: Vec<u8> = (0..n).map(|_| rng.random()).collect();
                v.splice(i..i, bytes);
            }
            3 if !v.is_empty() => {
                let i = rng.random_range(0..v.len());
                let n = rng.random_range(1..=(v.len() - i).min(64));
                v.drain(i..i + n);
            }
            4 if !v.is_empty() => {
                let i = rng.random_range(0..v.len());
                let n = rng.random_range(1..=(v.len() - i).min(64));
                let chunk = v[i..i + n].to_vec();
                let j = pos(rng, &v);
                v.splice(j..j, chunk);
            }
            5 => {
                let other = &corpus[rng.random_range(0..corpus.len())];
                if !other.is_empty() {
                    let a = rng.random_range(0..other.len());
                    let n = rng.random_range(1..=(other.len() - a).min(256));
                    let j = pos(rng, &v);
                    v.splice(j..j, other[a..a + n].iter().copied());
                }
            }
            6 | 7 if !dict.is_empty() => {
                let t = dict[rng.random_range(0..dict.len())];
                let j = pos(rng, &v);
                // Half the time the token replaces what is there (a value, a key).
                let cut = if rng.random_bool(0.5) {
                    (v.len() - j).min(rng.random_range(0..8))
                } else {
                    0
                };
                v.splice(j..j + cut, t.bytes());
            }
            _ => {
                let e = extreme(rng);
                let j = pos(rng, &v);
                let cut = (v.len() - j).min(e.len());
                v.splice(j..j + cut, e);
            }
        }
    }
    v.truncate(MAX_LEN);
    v
}

thread_local! {
    static QUIET: Cell<bool> = const { Cell::new(false) };
}

/// A panic hook that is silent on threads running a fuzz body (their panics are findings,
/// reported by the driver) and the previous hook everywhere else.
fn install_quiet_hook() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let prev = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !QUIET.with(Cell::get) {
                prev(info);
            }
        }));
    });
}

/// This thread's CPU time.
fn thread_cpu() -> Duration {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes the timespec we own.
    let r = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if r != 0 {
        return Duration::ZERO;
    }
    Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32)
}

fn message(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "non-string panic".into())
}

/// Runs `t` for `budget` with `seed`: the corpus first, then mutations.
pub fn run(t: &Target, seed: u64, budget: Budget) -> Stats {
    install_quiet_hook();
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ fnv(t.name));
    let mut body = (t.body)();
    let mut st = Stats::default();
    let t0 = Instant::now();
    let mut i = 0u64;
    loop {
        let more = match budget {
            Budget::Inputs(n) => i < n,
            Budget::Time(d) => t0.elapsed() < d,
        };
        if !more {
            break;
        }
        let input = match t.corpus.get(i as usize) {
            Some(seed) => seed.clone(),
            None => {
                let base = &t.corpus[rng.random_range(0..t.corpus.len())];
                mutate(&mut rng, base, &t.corpus, t.dictionary)
            }
        };
        i += 1;
        let s = thread_cpu();
        QUIET.with(|q| q.set(true));
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| body(&input)));
        QUIET.with(|q| q.set(false));
        let took = thread_cpu().saturating_sub(s);
        st.slowest_s = st.slowest_s.max(took.as_secs_f64());
        match r {
            Err(p) => {
                st.findings.push(Finding {
                    target: t.name,
                    message: message(p.as_ref()),
                    input,
                });
                body = (t.body)();
            }
            Ok(()) if took > SLOW_INPUT => st.findings.push(Finding {
                target: t.name,
                message: format!("slow: {:.1} s of CPU time", took.as_secs_f64()),
                input,
            }),
            Ok(()) => {}
        }
    }
    st.inputs = i;
    st.seconds = t0.elapsed().as_secs_f64();
    st
}

fn fnv(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_driver_reports_a_panicking_body_with_its_input() {
        let t = Target {
            name: "panics_on_x",
            covers: "test",
            corpus: vec![b"abc".to_vec()],
            dictionary: &["x"],
            body: || {
                Box::new(|d| {
                    if d.contains(&b'x') {
                        panic!("found an x");
                    }
                })
            },
        };
        let st = run(&t, 1, Budget::Inputs(2000));
        assert_eq!(st.inputs, 2000);
        assert!(!st.findings.is_empty());
        assert_eq!(st.findings[0].message, "found an x");
        assert!(st.findings[0].input.contains(&b'x'));
        // Deterministic for a seed.
        let again = run(&t, 1, Budget::Inputs(2000));
        assert_eq!(again.findings.len(), st.findings.len());
        assert_eq!(again.findings[0].input, st.findings[0].input);
    }
}
