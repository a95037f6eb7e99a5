//! One network of the agent, in f32 or int8, behind one type.

use cb_core::Model;
use cb_core::blob::{self, Precision as BlobPrecision};
use cb_core::quant::QuantModel;

use crate::error::{AgentError, Role};
use crate::precision::Precision;

/// A validated cb-core model borrowed from blob bytes, f32 or int8.
// No allocator to box the larger variant into: the agent holds two of these
// (about 3 KiB each on a Cortex-M4) as plain state.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum Net<'a> {
    /// An f32 blob.
    F32(Model<'a>),
    /// An int8 blob.
    Int8(QuantModel<'a>),
}

impl<'a> Net<'a> {
    /// Decode and validate `bytes` as the `role` network, of whichever
    /// precision the blob is.
    pub fn from_bytes(bytes: &'a [u8], role: Role) -> Result<Self, AgentError> {
        let core = |error| AgentError::Core { role, error };
        let decoded = blob::decode(bytes).map_err(core)?;
        Ok(match decoded.precision {
            BlobPrecision::F32 => Net::F32(Model::from_blob(decoded).map_err(core)?),
            BlobPrecision::Int8(_) => Net::Int8(QuantModel::from_blob(decoded).map_err(core)?),
        })
    }

    /// The network's arithmetic.
    pub fn precision(&self) -> Precision {
        match self {
            Net::F32(_) => Precision::F32,
            Net::Int8(_) => Precision::Int8,
        }
    }

    /// Elements of one input frame.
    pub fn input_len(&self) -> usize {
        match self {
            Net::F32(m) => m.input_len(),
            Net::Int8(m) => m.input_len(),
        }
    }

    /// Multiply-accumulates of one forward pass.
    pub fn macs(&self) -> usize {
        match self {
            Net::F32(m) => m.macs(),
            Net::Int8(m) => m.macs(),
        }
    }

    /// Weights and biases.
    pub fn params(&self) -> usize {
        match self {
            Net::F32(m) => m.params(),
            Net::Int8(m) => m.params(),
        }
    }

    /// f32 scratch elements a forward pass needs (0 for int8).
    pub fn scratch_f32(&self) -> usize {
        match self {
            Net::F32(m) => m.scratch_len(),
            Net::Int8(_) => 0,
        }
    }

    /// i8 scratch elements a forward pass needs (0 for f32).
    pub fn scratch_i8(&self) -> usize {
        match self {
            Net::F32(_) => 0,
            Net::Int8(m) => m.scratch_len(),
        }
    }

    /// The architecture's heads.
    pub fn heads(&self) -> cb_core::blob::Heads {
        match self {
            Net::F32(m) => m.architecture().heads,
            Net::Int8(m) => m.architecture().heads,
        }
    }
}
