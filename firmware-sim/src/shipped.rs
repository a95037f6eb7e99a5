//! The trained agent that ships inside the binary: the blobs and manifest in
//! `firmware-sim/agent/` (built by the `ship-agent` binary; `agent.json` gives
//! the commands), embedded with `include_bytes!` so the main job needs no
//! files. The firmware embeds the same files.

use cb_onboard::Precision;

use firmware_sim::ship::Manifest;

/// f32 policy blob.
pub const POLICY_F32: &[u8] = include_bytes!("../agent/policy-f32.cbnb");
/// f32 compressor blob.
pub const COMPRESSOR_F32: &[u8] = include_bytes!("../agent/compressor-f32.cbnb");
/// int8 policy blob.
pub const POLICY_INT8: &[u8] = include_bytes!("../agent/policy-int8.cbnb");
/// int8 compressor blob.
pub const COMPRESSOR_INT8: &[u8] = include_bytes!("../agent/compressor-int8.cbnb");
/// `agent.json`.
const MANIFEST: &str = include_str!("../agent/agent.json");

/// The shipped policy and compressor blobs of one precision.
pub fn blobs(precision: Precision) -> (&'static [u8], &'static [u8]) {
    match precision {
        Precision::F32 => (POLICY_F32, COMPRESSOR_F32),
        Precision::Int8 => (POLICY_INT8, COMPRESSOR_INT8),
    }
}

/// The parsed manifest.
pub fn manifest() -> Result<Manifest, serde_json::Error> {
    serde_json::from_str(MANIFEST)
}
