//! Replaying a simulation through an evaluation session, pair by pair, against its ground truth:
//! the loop the simulator benchmarks share.

use std::collections::HashMap;
use std::ops::ControlFlow;

use bioglove_core::protocol::{Decoder, Event};
use bioglove_core::session::EvaluationSession;
use bioglove_core::{DeviceProfile, ImuId};
use bioglove_sim::{Simulation, TruthRow};

/// Feeds the stream of `sim` through `session` and calls `on_pair(session, row)` each time the
/// session has formed a new pair of frames whose hand and arm frames belong to the same loop of
/// the glove, with that loop's truth row. `on_pair` may stop the replay with `Break`.
pub fn for_each_scored_pair<E>(
    sim: &Simulation,
    profile: &DeviceProfile,
    session: &mut EvaluationSession,
    mut on_pair: impl FnMut(&mut EvaluationSession, &TruthRow) -> Result<ControlFlow<()>, E>,
) -> Result<(), E> {
    // The truth row of each loop, found by the receive time of its arm frame.
    let by_arm_time: HashMap<u64, &TruthRow> = sim
        .truth
        .iter()
        .filter_map(|r| r.arm_receive_t_s.map(|t| (t.to_bits(), r)))
        .collect();
    let mut decoder = Decoder::with_profile(profile);
    let mut events = Vec::new();
    let mut pairs = 0;
    let mut last_hand_t_s = f64::NAN;
    for n in &sim.notifications {
        events.clear();
        decoder.push(&n.bytes, n.receive_t_s, &mut events);
        for event in &events {
            session.push_event(event);
            let Event::Sample(sample) = event else {
                continue;
            };
            if sample.imu == ImuId::Hand {
                last_hand_t_s = sample.t_s;
            }
            if session.stats().pairs == pairs {
                continue;
            }
            pairs = session.stats().pairs;
            let Some(row) = by_arm_time.get(&sample.t_s.to_bits()) else {
                continue;
            };
            // A pair must be the hand and arm frames of the same loop.
            if row.hand_receive_t_s != Some(last_hand_t_s) {
                continue;
            }
            if on_pair(session, row)?.is_break() {
                return Ok(());
            }
        }
    }
    Ok(())
}
