//! `rgf-sim`: whole scenarios on the laptop side — several mobile manipulators, each with
//! its own mock HAL, 25 Hz fabrics controller and 10 Hz grasp planner, decentralized, on
//! simulated time — with the local-planner benchmark metrics, seeded batches, pictures
//! ([`plot`]) and MCAP recordings ([`record`]).
//!
//! * [`scenario`]: the TOML scenario format (strict, validated) and seeded variations.
//! * [`family`]: `[family]` files that draw a whole layout per seed, each with a witness
//!   grasp per robot ([`witness`]).
//! * [`run`]: one run of one scene in one [`run::Method`]; [`pick`]: its pick-and-place
//!   part (the task layer per robot with jobs, the objects it moves).
//! * [`batch`]: N seeded runs in parallel and their summary (Wilson interval, medians).

pub mod batch;
mod carried;
pub mod dds;
pub mod family;
mod knock;
pub mod person;
pub mod pick;
pub mod plot;
pub mod record;
pub mod result;
pub mod run;
pub mod scenario;
pub(crate) mod score;
pub mod witness;
pub mod world;

pub use knock::Knock;
pub use result::RunResult;
pub use run::{Method, SimConfig};
pub use scenario::{Scenario, Scene};
