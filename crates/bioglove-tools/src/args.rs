//! Command-line values shared by several tools.

use bioglove_core::{Limb, Placement};

/// Limb, as a command-line value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LimbArg {
    /// Left arm.
    Left,
    /// Right arm.
    Right,
}

impl From<LimbArg> for Limb {
    fn from(arg: LimbArg) -> Limb {
        match arg {
            LimbArg::Left => Limb::Left,
            LimbArg::Right => Limb::Right,
        }
    }
}

/// Hand IMU placement, as a command-line value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PlacementArg {
    /// Back of the hand.
    Top,
    /// Palm.
    Palm,
}

impl From<PlacementArg> for Placement {
    fn from(arg: PlacementArg) -> Placement {
        match arg {
            PlacementArg::Top => Placement::Top,
            PlacementArg::Palm => Placement::Palm,
        }
    }
}
