//! The DP results baked into the FMU, as data: the embedded bytes of the
//! closed-loop schedule of each baked cycle (`dpSchedule`) and of the
//! cycle-independent policy (`dpPolicy`), and their binary format.
//!
//! The tables are committed under `data/tables/` and embedded here; the
//! optimiser (`crate::dp`, `cargo xtask dp --bake`) writes them, and a test
//! fails when they are not exactly what it produces. What the controller
//! makes of them is in [`super::control`].

pub mod format;

use super::params::Cycle;

const UDDS_TABLE: &[u8] = include_bytes!("../../../data/tables/udds.dptab");
const JP1015_TABLE: &[u8] = include_bytes!("../../../data/tables/jp1015.dptab");
const POLICY_TABLE: &[u8] = include_bytes!("../../../data/tables/policy.dptab");

/// The file name of a cycle's baked schedule under `data/tables/`.
pub fn schedule_file_name(cycle: Cycle) -> String {
    format!("{}.dptab", cycle.name())
}

/// The file name of the baked policy under `data/tables/`.
pub const POLICY_FILE_NAME: &str = "policy.dptab";

/// The embedded bytes of a cycle's schedule.
pub fn baked_schedule_bytes(cycle: Cycle) -> &'static [u8] {
    match cycle {
        Cycle::Udds => UDDS_TABLE,
        Cycle::Jp1015 => JP1015_TABLE,
    }
}

pub fn baked_policy_bytes() -> &'static [u8] {
    POLICY_TABLE
}

/// Every baked table, in a fixed order, folded into the GUID. Borrowed
/// from the library image: nothing is copied, so nothing outlives an unload.
pub fn baked_tables() -> [&'static [u8]; 3] {
    [
        baked_schedule_bytes(Cycle::Udds),
        baked_schedule_bytes(Cycle::Jp1015),
        POLICY_TABLE,
    ]
}
