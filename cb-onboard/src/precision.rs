//! The arithmetic an onboard network runs in, named by the errors, the
//! telemetry and the networks alike (its own file, so that none of them
//! depends on another for it).

/// Arithmetic of a network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Precision {
    /// f32 weights and arithmetic; the bonus in f32.
    F32,
    /// int8 weights and activations (TensorFlow-Lite-Micro arithmetic); the
    /// bonus in Q16.16 fixed point, with no float after the input.
    Int8,
}

impl core::fmt::Display for Precision {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Precision::F32 => "f32",
            Precision::Int8 => "int8",
        })
    }
}
