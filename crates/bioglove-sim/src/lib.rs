//! # bioglove-sim
//!
//! A virtual BioGlove: a kinematic model of the forearm and the hand, an MPU-9250-like sensor
//! model, the glove's loop and BLE link, and a library of scenarios with ground truth. Its output
//! is the glove's wire stream (SPEC §2), so everything downstream runs through the real decoder.
//!
//! - [`kinematics`]: the generative model of the wrist-angle conventions (segments, mounts,
//!   lever arms, local field, disturbances) and the true physics each IMU feels;
//! - [`sensor`]: noise, biases, scale and axis errors, hard iron, the at-rest calibration,
//!   quantisation (figures from the MPU-9250 product specification);
//! - [`glove`]: the loop, frame losses, BLE notifications, the `cal` → ACK1/ACK2/ACK3 exchange,
//!   [`simulate`] and the live [`VirtualGlove`];
//! - [`scenario`]: the scenario library ([`Scenario::list`], [`Scenario::by_name`]);
//! - [`rng`]: the seeded generator every random draw comes from.
//!
//! ```
//! use bioglove_core::protocol::{Decoder, Event};
//! use bioglove_sim::{Scenario, SimConfig, simulate};
//!
//! let scenario = Scenario::by_name("flexion_palm_down").unwrap();
//! let sim = simulate(&scenario, &SimConfig { seed: 7, ..SimConfig::default() }).unwrap();
//! let mut decoder = Decoder::new();
//! let mut events = Vec::new();
//! for n in &sim.notifications {
//!     decoder.push(&n.bytes, n.receive_t_s, &mut events);
//! }
//! let received = sim.truth.iter().filter(|r| r.hand_receive_t_s.is_some()).count()
//!     + sim.truth.iter().filter(|r| r.arm_receive_t_s.is_some()).count();
//! assert_eq!(decoder.stats().frames as usize, received);
//! ```
#![deny(missing_docs)]

pub mod glove;
pub mod kinematics;
pub mod rng;
pub mod scenario;
pub mod sensor;

pub use glove::{
    Notification, SimConfig, SimError, Simulation, Timing, TruthRow, VirtualGlove, simulate,
    truth_csv,
};
pub use kinematics::{BodyGeometry, EarthField, MagneticDipole, MagneticDisturbance, Pose};
pub use scenario::{Motion, RigidityExpectation, Scenario, ScenarioInfo, Track};
pub use sensor::{Reading, Residue, SensorModel};
