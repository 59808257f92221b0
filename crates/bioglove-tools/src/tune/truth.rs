//! The ground-truth CSV (as `bioglove simulate` writes it) and its alignment with decoded frames.
//!
//! Columns are found by name, so extra columns and any order are fine. Needed: `t_s` and either
//! the studied IMU's sensor quaternion `q_<imu>_sensor_{w,x,y,z}` (sensor → earth, NWU) or, for
//! a reference such as an angle gauge, one or more z-y-x Tait-Bryan angle columns
//! (`<imu>_roll_deg` or `roll_deg`, likewise pitch and yaw). Used when present:
//! `<imu>_receive_t_s` (when that IMU's frame of the row arrived; empty when it was lost) and
//! `static_hold` (0/1).

use std::collections::HashMap;
use std::path::Path;

use anyhow::{Context, bail};
use bioglove_core::euler::tait_bryan_zyx;
use bioglove_core::{ImuId, ImuSample};
use nalgebra::{Quaternion, UnitQuaternion};

/// Largest truth file read, bytes.
const MAX_BYTES: u64 = 512 * 1024 * 1024;

/// Largest difference between a frame's receive time in the input and in the truth for the two
/// to be the same arrival, seconds (both files write microseconds).
const RECEIVE_TIME_TOLERANCE_S: f64 = 1e-4;

/// Share of an input's frames that must find their receive time in the truth.
const MIN_PAIRED_FRACTION: f64 = 0.9;

/// The truth table: named numeric columns, `None` for empty cells.
#[derive(Debug, Clone)]
pub struct TruthTable {
    columns: HashMap<String, Vec<Option<f64>>>,
    rows: usize,
}

/// True angles per row and which of them exist.
struct TruthAngles {
    angles: Vec<Option<[f64; 3]>>,
    available: [bool; 3],
}

/// The truth at each decoded sample.
#[derive(Debug, Clone)]
pub struct Aligned {
    /// True roll, pitch, yaw (deg) at each sample (zeros where not covered).
    pub truth_deg: Vec<[f64; 3]>,
    /// Static-hold flag at each sample.
    pub static_hold: Vec<bool>,
    /// Whether the truth covers the sample.
    pub covered: Vec<bool>,
    /// Which of roll, pitch, yaw the truth gives (all three from a quaternion; from angle
    /// columns, those present).
    pub available: [bool; 3],
}

fn imu_key(imu: ImuId) -> &'static str {
    match imu {
        ImuId::Hand => "hand",
        ImuId::Arm => "arm",
    }
}

impl TruthTable {
    /// Reads a truth CSV file.
    pub fn read(path: &Path) -> anyhow::Result<TruthTable> {
        let size = std::fs::metadata(path)
            .with_context(|| format!("cannot read {}", path.display()))?
            .len();
        if size > MAX_BYTES {
            bail!("{} is larger than {MAX_BYTES} bytes", path.display());
        }
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        TruthTable::parse(&text).with_context(|| format!("bad truth CSV {}", path.display()))
    }

    /// Parses truth CSV text.
    pub fn parse(text: &str) -> anyhow::Result<TruthTable> {
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty());
        let Some((_, header)) = lines.next() else {
            bail!("empty file")
        };
        let names: Vec<String> = header.split(',').map(|s| s.trim().to_string()).collect();
        let mut columns: Vec<Vec<Option<f64>>> = vec![Vec::new(); names.len()];
        let mut rows = 0;
        for (n, line) in lines {
            let cells: Vec<&str> = line.split(',').collect();
            if cells.len() != names.len() {
                bail!(
                    "line {}: {} fields, the header has {}",
                    n + 1,
                    cells.len(),
                    names.len()
                );
            }
            for (c, cell) in cells.iter().enumerate() {
                let cell = cell.trim();
                let v = if cell.is_empty() {
                    None
                } else {
                    match cell {
                        "true" => Some(1.0),
                        "false" => Some(0.0),
                        _ => Some(
                            cell.parse::<f64>()
                                .ok()
                                .filter(|v| v.is_finite())
                                .with_context(|| {
                                    format!(
                                        "line {}: column {:?}: {cell:?} is not a finite number",
                                        n + 1,
                                        names[c]
                                    )
                                })?,
                        ),
                    }
                };
                columns[c].push(v);
            }
            rows += 1;
        }
        if rows == 0 {
            bail!("no data rows");
        }
        Ok(TruthTable {
            columns: names.into_iter().zip(columns).collect(),
            rows,
        })
    }

    /// Number of data rows.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// True when the table says which frames of `imu` arrived (a `<imu>_receive_t_s` column, as
    /// `bioglove simulate` writes it).
    pub fn has_receive_times(&self, imu: ImuId) -> bool {
        self.column(&format!("{}_receive_t_s", imu_key(imu)))
            .is_some()
    }

    fn column(&self, name: &str) -> Option<&[Option<f64>]> {
        self.columns.get(name).map(Vec::as_slice)
    }

    fn required(&self, name: &str) -> anyhow::Result<&[Option<f64>]> {
        self.column(name)
            .with_context(|| format!("the truth has no column {name:?}"))
    }

    /// The true orientation of `imu`'s sensor in every row (`None` where a cell is empty or the
    /// quaternion is degenerate).
    pub fn sensor_quaternions(
        &self,
        imu: ImuId,
    ) -> anyhow::Result<Vec<Option<UnitQuaternion<f64>>>> {
        let key = imu_key(imu);
        let [w, x, y, z] = ["w", "x", "y", "z"].map(|c| format!("q_{key}_sensor_{c}"));
        let (w, x, y, z) = (
            self.required(&w)?,
            self.required(&x)?,
            self.required(&y)?,
            self.required(&z)?,
        );
        Ok((0..self.rows)
            .map(|r| {
                let q = Quaternion::new(w[r]?, x[r]?, y[r]?, z[r]?);
                (q.norm() > 1e-9).then(|| UnitQuaternion::from_quaternion(q))
            })
            .collect())
    }

    /// The true roll, pitch, yaw of `imu` in every row: from its sensor quaternion when the
    /// table has one, else from angle columns (`<imu>_roll_deg` or `roll_deg`, and so on; an
    /// angle gauge gives one), angles without a column reading 0 and marked unavailable.
    fn truth_angles(&self, imu: ImuId) -> anyhow::Result<TruthAngles> {
        let key = imu_key(imu);
        if self.column(&format!("q_{key}_sensor_w")).is_some() {
            let quats = self.sensor_quaternions(imu)?;
            let angles = quats
                .iter()
                .map(|q| {
                    q.map(|q| {
                        let e = tait_bryan_zyx(&q);
                        [e.roll_deg, e.pitch_deg, e.yaw_deg]
                    })
                })
                .collect();
            return Ok(TruthAngles {
                angles,
                available: [true; 3],
            });
        }
        let cols: Vec<Option<&[Option<f64>]>> = ["roll", "pitch", "yaw"]
            .iter()
            .map(|a| {
                self.column(&format!("{key}_{a}_deg"))
                    .or_else(|| self.column(&format!("{a}_deg")))
            })
            .collect();
        let available = [cols[0].is_some(), cols[1].is_some(), cols[2].is_some()];
        if !available.iter().any(|&a| a) {
            bail!(
                "the truth has neither the quaternion q_{key}_sensor_{{w,x,y,z}} nor angle columns ({key}_roll_deg or roll_deg, …)"
            );
        }
        let angles = (0..self.rows)
            .map(|r| {
                let mut out = [0.0; 3];
                for (k, c) in cols.iter().enumerate() {
                    if let Some(c) = c {
                        out[k] = c[r]?;
                    }
                }
                Some(out)
            })
            .collect();
        Ok(TruthAngles { angles, available })
    }

    /// The truth at each of `samples` (all of `imu`, in order).
    ///
    /// With a `<imu>_receive_t_s` column that lists exactly as many received frames as there are
    /// samples, the n-th sample is the n-th received frame: that pairs each frame with the
    /// instant it was sampled, whatever times the samples carry (a bare stream's are synthetic).
    /// Otherwise samples are matched by time (`synthetic_times` forbids that), to the received
    /// frame with the nearest receive time if that column exists, or else to the row nearest in
    /// `t_s`, within half the median row spacing.
    pub fn align(
        &self,
        imu: ImuId,
        samples: &[ImuSample],
        synthetic_times: bool,
    ) -> anyhow::Result<Aligned> {
        let truth = self.truth_angles(imu)?;
        let still = self.column("static_hold");
        let t = self.required("t_s")?;
        let receive = self.column(&format!("{}_receive_t_s", imu_key(imu)));
        let received_rows: Vec<usize> = match receive {
            Some(col) => (0..self.rows).filter(|&r| col[r].is_some()).collect(),
            None => Vec::new(),
        };
        let row_of: Vec<Option<usize>> = if receive.is_some()
            && received_rows.len() == samples.len()
        {
            received_rows.iter().map(|&r| Some(r)).collect()
        } else if synthetic_times && receive.is_none() {
            bail!(
                "cannot pair frames with the truth: the frame times are made up (--fixed-dt), and the truth has no {}_receive_t_s column to pair them by order; leave out --fixed-dt",
                imu_key(imu)
            );
        } else if synthetic_times {
            bail!(
                "cannot pair frames with the truth: the stream has {} frames of the {} IMU, the truth lists {} received, and the frame times are synthetic",
                samples.len(),
                imu_key(imu),
                received_rows.len()
            );
        } else {
            let by_receive_time = receive.is_some() && !received_rows.is_empty();
            let (times, rows): (Vec<f64>, Vec<usize>) = match receive {
                Some(col) if by_receive_time => received_rows
                    .iter()
                    .map(|&r| (col[r].unwrap_or(0.0), r))
                    .unzip(),
                _ => (0..self.rows).filter_map(|r| t[r].map(|v| (v, r))).unzip(),
            };
            if times.windows(2).any(|w| w[1] < w[0]) {
                bail!("the truth's times are not in order");
            }
            let tolerance = if by_receive_time {
                // The same arrival on the same clock: equal up to the files' rounding. Anything
                // looser pairs the frames of another run that arrived at similar times.
                RECEIVE_TIME_TOLERANCE_S
            } else {
                let mut gaps: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
                gaps.sort_by(f64::total_cmp);
                gaps.get(gaps.len() / 2).copied().unwrap_or(0.05).max(1e-6) * 0.5
            };
            let row_of: Vec<Option<usize>> = samples
                .iter()
                .map(|s| {
                    let i = times.partition_point(|&x| x < s.t_s);
                    [i.checked_sub(1), Some(i)]
                        .into_iter()
                        .flatten()
                        .filter(|&j| j < times.len())
                        .min_by(|&a, &b| {
                            (times[a] - s.t_s)
                                .abs()
                                .total_cmp(&(times[b] - s.t_s).abs())
                        })
                        .filter(|&j| (times[j] - s.t_s).abs() <= tolerance)
                        .map(|j| rows[j])
                })
                .collect();
            let paired = row_of.iter().filter(|r| r.is_some()).count();
            if by_receive_time && (paired as f64) < MIN_PAIRED_FRACTION * samples.len() as f64 {
                bail!(
                    "only {paired} of {} frames of the {} IMU arrived at a receive time the truth lists: the input and the truth are not from the same run",
                    samples.len(),
                    imu_key(imu)
                );
            }
            row_of
        };
        let mut out = Aligned {
            available: truth.available,
            truth_deg: Vec::with_capacity(samples.len()),
            static_hold: Vec::with_capacity(samples.len()),
            covered: Vec::with_capacity(samples.len()),
        };
        for row in row_of {
            let e = row.and_then(|r| truth.angles[r]);
            out.truth_deg.push(e.unwrap_or([0.0; 3]));
            out.covered.push(e.is_some());
            out.static_hold.push(
                row.zip(still)
                    .and_then(|(r, c)| c[r])
                    .is_some_and(|v| v != 0.0),
            );
        }
        if !out.covered.iter().any(|&c| c) {
            bail!(
                "no frame of the {} IMU could be paired with a truth row",
                imu_key(imu)
            );
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn sample(t_s: f64) -> ImuSample {
        ImuSample {
            imu: ImuId::Hand,
            t_s,
            accel_g: Vector3::z(),
            gyro_dps: Vector3::zeros(),
            mag_mg: Vector3::x(),
        }
    }

    const CSV: &str = "t_s,hand_receive_t_s,static_hold,q_hand_sensor_w,q_hand_sensor_x,q_hand_sensor_y,q_hand_sensor_z\n\
        0.0,0.01,1,1,0,0,0\n\
        0.1,,1,1,0,0,0\n\
        0.2,0.21,0,0.9238795,0.3826834,0,0\n";

    #[test]
    fn pairs_frames_in_order_with_received_rows() {
        let t = TruthTable::parse(CSV).unwrap();
        assert_eq!(t.rows(), 3);
        assert!(t.has_receive_times(ImuId::Hand) && !t.has_receive_times(ImuId::Arm));
        // Two frames arrived (rows 0 and 2): the second sample is the 45° roll row.
        let a = t
            .align(ImuId::Hand, &[sample(5.0), sample(6.0)], true)
            .unwrap();
        assert_eq!(a.covered, vec![true, true]);
        assert!((a.truth_deg[1][0] - 45.0).abs() < 1e-4);
        assert_eq!(a.static_hold, vec![true, false]);
    }

    #[test]
    fn falls_back_to_receive_times() {
        let t = TruthTable::parse(CSV).unwrap();
        // One sample, two received rows (the input was cut short): matched by receive time.
        let a = t.align(ImuId::Hand, &[sample(0.21)], false).unwrap();
        assert_eq!(a.covered, vec![true]);
        assert!((a.truth_deg[0][0] - 45.0).abs() < 1e-4);
        // Frames whose receive times the truth does not list (another run, another clock) are
        // refused rather than paired with the nearest row.
        let err = t
            .align(
                ImuId::Hand,
                &[sample(0.011), sample(0.209), sample(3.0)],
                false,
            )
            .unwrap_err();
        assert!(err.to_string().contains("not from the same run"), "{err}");
        assert!(t.align(ImuId::Hand, &[sample(0.0); 3], true).is_err());
    }

    #[test]
    fn an_angle_gauge_column_is_truth_for_that_angle_only() {
        let t =
            TruthTable::parse("t_s,roll_deg,static_hold\n0.0,0,1\n0.05,30,1\n0.1,,1\n").unwrap();
        let a = t
            .align(
                ImuId::Hand,
                &[sample(0.0), sample(0.05), sample(0.1)],
                false,
            )
            .unwrap();
        assert_eq!(a.available, [true, false, false]);
        assert_eq!(a.covered, vec![true, true, false]);
        assert_eq!(a.truth_deg[1], [30.0, 0.0, 0.0]);
        // The IMU-specific column wins over the generic one.
        let t = TruthTable::parse("t_s,yaw_deg,hand_yaw_deg\n0.0,1,2\n").unwrap();
        let a = t.align(ImuId::Hand, &[sample(0.0)], false).unwrap();
        assert!(!t.has_receive_times(ImuId::Hand));
        let err = t
            .align(ImuId::Hand, &[sample(0.0)], true)
            .unwrap_err()
            .to_string();
        assert!(err.contains("no hand_receive_t_s column"), "{err}");
        assert_eq!(
            (a.available, a.truth_deg[0]),
            ([false, false, true], [0.0, 0.0, 2.0])
        );
    }

    #[test]
    fn rejects_malformed_tables() {
        assert!(TruthTable::parse("").is_err());
        assert!(TruthTable::parse("t_s,a\n").is_err());
        assert!(TruthTable::parse("t_s,a\n1,2,3\n").is_err());
        assert!(TruthTable::parse("t_s,a\n1,x\n").is_err());
        let t = TruthTable::parse("t_s,a\n1,2\n").unwrap();
        assert!(t.align(ImuId::Hand, &[sample(1.0)], false).is_err());
    }
}
