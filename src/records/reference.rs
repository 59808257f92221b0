//! Reference values the records pages compare a patient with: normal range of motion, the
//! functional range daily tasks need, and the smallest change that is more than measurement
//! error. Each figure carries its source; the pages print the same citations.
//!
//! - Normal active range of motion: American Academy of Orthopaedic Surgeons, *Joint Motion:
//!   Method of Measuring and Recording* (1965), the values repeated in Greene & Heckman, *The
//!   Clinical Measurement of Joint Motion*, AAOS 1994: wrist flexion 80°, extension 70°, radial
//!   deviation 20°, ulnar deviation 30°; forearm pronation 80°, supination 80°.
//! - Functional wrist motion: Ryu J, Cooney WP, Askew LJ, An KN, Chao EY. Functional ranges of
//!   motion of the wrist joint. J Hand Surg Am 1991;16(3):409–419 (most daily tasks with 54°
//!   flexion, 60° extension, 17° radial and 40° ulnar deviation). The smaller figures of Palmer
//!   AK, Werner FW, Murphy D, Glisson R. Functional wrist motion: a biomechanical study. J Hand
//!   Surg Am 1985;10(1):39–46 (5° flexion, 30° extension, 10° radial, 15° ulnar deviation) are
//!   shown next to them.
//! - Functional forearm rotation: Morrey BF, Askew LJ, Chao EY. A biomechanical study of normal
//!   functional elbow motion. J Bone Joint Surg Am 1981;63(6):872–877 (50° pronation, 50°
//!   supination).
//! - Minimal detectable change: Reissner L, Fischer G, List R, Taylor WR, Giovanoli P, Calcagni
//!   M. Minimal detectable difference of the finger and wrist range of motion: comparison of
//!   goniometry and 3D motion analysis. J Orthop Surg Res 2019;14:173. Their minimal detectable
//!   difference was 5–12° for 3D motion analysis (12–30° for a manual goniometer); an IMU
//!   glove measures like the former, and the upper end, 12°, is taken so that a change marked
//!   as one is not measurement error.

use crate::domain::Measure;

/// A figure and the source it comes from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cited {
    /// Degrees.
    pub deg: f64,
    /// Short citation shown next to the figure.
    pub source: &'static str,
}

/// The reference values of one movement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reference {
    /// Normal active range of motion.
    pub normal: Cited,
    /// The range most daily tasks need.
    pub functional: Cited,
    /// A smaller functional figure of another study, when there is one.
    pub functional_alt: Option<Cited>,
}

const AAOS: &str = "AAOS 1965; Greene & Heckman 1994";
const RYU: &str = "Ryu et al. 1991";
const PALMER: &str = "Palmer et al. 1985";
const MORREY: &str = "Morrey et al. 1981";

/// The source of [`MDC_DEG`].
pub const MDC_SOURCE: &str = "Reissner et al. 2019";

/// Minimal detectable change of a maximum angle, degrees (see the module docs).
pub const MDC_DEG: f64 = 12.0;

/// The source of [`mdc95`].
pub const MDC_FROM_SEM_SOURCE: &str = "Weir 2005";

/// The minimal detectable change (95 % confidence) between two measurements whose standard
/// errors of measurement are `sem_a` and `sem_b`, degrees.
///
/// Weir (2005) gives MDC95 = 1.96 · √2 · SEM: the difference of two measurements, each with
/// error SEM, has a standard deviation of √2 · SEM, and 1.96 of those bound 95 % of the
/// differences that error alone produces. With two evaluations of different quality the
/// errors are still independent, so the difference's standard deviation is √(SEM_a² + SEM_b²),
/// which is √2 · SEM when they are equal. An evaluation's angle uncertainty (its quality marks'
/// one-standard-deviation estimate of the angle error) stands in for its SEM.
pub fn mdc95(sem_a: f64, sem_b: f64) -> f64 {
    1.96 * sem_a.hypot(sem_b)
}

/// Full citations, as the pages list them.
pub const CITATIONS: [&str; 6] = [
    "American Academy of Orthopaedic Surgeons. Joint Motion: Method of Measuring and Recording. 1965; Greene WB, Heckman JD (eds). The Clinical Measurement of Joint Motion. AAOS, 1994.",
    "Ryu J, Cooney WP, Askew LJ, An KN, Chao EY. Functional ranges of motion of the wrist joint. J Hand Surg Am 1991;16(3):409–419.",
    "Palmer AK, Werner FW, Murphy D, Glisson R. Functional wrist motion: a biomechanical study. J Hand Surg Am 1985;10(1):39–46.",
    "Morrey BF, Askew LJ, Chao EY. A biomechanical study of normal functional elbow motion. J Bone Joint Surg Am 1981;63(6):872–877.",
    "Reissner L, Fischer G, List R, Taylor WR, Giovanoli P, Calcagni M. Minimal detectable difference of the finger and wrist range of motion: comparison of goniometry and 3D motion analysis. J Orthop Surg Res 2019;14:173.",
    "Weir JP. Quantifying test-retest reliability using the intraclass correlation coefficient and the SEM. J Strength Cond Res 2005;19(1):231–240.",
];

const fn c(deg: f64, source: &'static str) -> Cited {
    Cited { deg, source }
}

/// The reference values of `m`; `None` for rigidity improvement, which has no norm.
pub fn of(m: Measure) -> Option<Reference> {
    let (normal, functional, alt) = match m {
        Measure::Flexion => (80.0, c(54.0, RYU), Some(c(5.0, PALMER))),
        Measure::Extension => (70.0, c(60.0, RYU), Some(c(30.0, PALMER))),
        Measure::RadialDeviation => (20.0, c(17.0, RYU), Some(c(10.0, PALMER))),
        Measure::UlnarDeviation => (30.0, c(40.0, RYU), Some(c(15.0, PALMER))),
        Measure::Pronation => (80.0, c(50.0, MORREY), None),
        Measure::Supination => (80.0, c(50.0, MORREY), None),
        Measure::RigidityImprovement => return None,
    };
    Some(Reference {
        normal: c(normal, AAOS),
        functional,
        functional_alt: alt,
    })
}

/// The minimal detectable change of `m`, degrees; `None` where no cited figure exists.
pub fn mdc(m: Measure) -> Option<f64> {
    of(m).map(|_| MDC_DEG)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_angle_has_cited_references_and_rigidity_has_none() {
        for m in Measure::ALL {
            match of(m) {
                Some(r) => {
                    assert!(r.normal.deg > 0.0 && r.functional.deg > 0.0);
                    assert_eq!(mdc(m), Some(MDC_DEG));
                }
                None => assert_eq!(m, Measure::RigidityImprovement),
            }
        }
        // Ryu et al. found more ulnar deviation in daily tasks than the AAOS norm gives.
        let ulnar = of(Measure::UlnarDeviation).unwrap();
        assert!(ulnar.functional.deg > ulnar.normal.deg);
    }

    #[test]
    fn mdc_from_two_sems_is_weirs_formula() {
        // Equal errors: 1.96 · √2 · SEM.
        assert!((mdc95(3.0, 3.0) - 1.96 * 2f64.sqrt() * 3.0).abs() < 1e-12);
        // Unequal ones add in quadrature: 1.96 · 5 for 3 and 4.
        assert!((mdc95(3.0, 4.0) - 9.8).abs() < 1e-12);
    }
}
