//! A validated model borrowed from blob bytes, and its forward pass.

mod forward;
mod plan;

pub use forward::{Observation, Outputs, Posterior, Stage};
pub(crate) use plan::check_tensor;
pub use plan::{SlotSpec, tensor_slots};

use crate::blob::{self, Architecture, Blob, Preprocess};
use crate::error::{Error, Result};
use crate::normalise::ObservationNormaliser;
use plan::Plan;

/// A model ready to run: decoded, validated, with every size precomputed.
///
/// It borrows the blob bytes (weights are read in place, so a blob in flash stays
/// in flash) and owns only small descriptors (a few kilobytes).
///
/// # Examples
///
/// ```
/// # fn demo(blob_bytes: &[u8]) -> Result<(), cb_core::Error> {
/// use cb_core::Model;
/// let model = Model::from_bytes(blob_bytes)?;
/// let mut scratch = [0.0f32; 4096];
/// let scratch = scratch.get_mut(..model.scratch_len()).ok_or(
///     cb_core::Error::ScratchTooSmall { needed: model.scratch_len(), found: 4096 })?;
/// let pixels = [0u8; 64]; // one 1 x 8 x 8 frame
/// let posterior = model.posterior(&pixels[..], scratch)?;
/// let novelty = posterior.bonus; // KL[p(Z|x) || N(0, I)] in nats
/// # let _ = novelty; Ok(()) }
/// ```
#[derive(Debug, Clone)]
pub struct Model<'a> {
    architecture: Architecture,
    preprocess: Preprocess,
    plan: Plan<'a>,
}

impl<'a> Model<'a> {
    /// Decode and validate a blob. Checks the magic, format version, CRC-32, the
    /// encoding, that every tensor has the name, shape and length its slot needs,
    /// that all values are finite and all stds positive, and that every layer can
    /// run on the shape that reaches it. Never panics, never allocates.
    pub fn from_bytes(bytes: &'a [u8]) -> Result<Self> {
        Self::from_blob(blob::decode(bytes)?)
    }

    /// Validate an already decoded blob (see [`Model::from_bytes`]).
    pub fn from_blob(blob: Blob<'a>) -> Result<Self> {
        let plan = plan::plan(&blob)?;
        Ok(Self {
            architecture: blob.architecture,
            preprocess: blob.preprocess,
            plan,
        })
    }

    /// The network's architecture, as the blob describes it.
    pub fn architecture(&self) -> &Architecture {
        &self.architecture
    }

    /// The observation normaliser frozen in the blob.
    pub fn normaliser(&self) -> ObservationNormaliser<'a> {
        ObservationNormaliser::new(self.plan.mean, self.plan.std, self.preprocess)
    }

    /// Elements of one observation (`C * H * W`).
    pub fn input_len(&self) -> usize {
        self.plan.input_len
    }

    /// Length of the trunk's flat feature vector.
    pub fn feature_len(&self) -> usize {
        self.plan.features
    }

    /// Size `K` of the latent, if the model has a compressor head.
    pub fn latent_len(&self) -> Option<usize> {
        self.plan.compressor.map(|(mu, _)| mu.outputs)
    }

    /// Number of trainable parameters (normaliser statistics excluded).
    pub fn params(&self) -> usize {
        self.plan.params
    }

    /// Multiply-accumulates of one forward pass through the trunk and all heads.
    pub fn macs(&self) -> usize {
        self.plan.macs
    }

    /// How many f32 of scratch one forward pass needs: two activation buffers,
    /// the packed-patch buffer of the largest convolution and the head outputs.
    pub fn scratch_len(&self) -> usize {
        // Cannot overflow: validation checked each term against the address
        // space, and their sum is bounded by a few times the largest one.
        self.layout().map_or(usize::MAX, |l| l.total)
    }

    fn layout(&self) -> Result<forward::Layout> {
        forward::Layout::new(&self.plan)
    }

    fn check_scratch(&self, scratch: &[f32]) -> Result<forward::Layout> {
        let layout = self.layout()?;
        if scratch.len() < layout.total {
            return Err(Error::ScratchTooSmall {
                needed: layout.total,
                found: scratch.len(),
            });
        }
        Ok(layout)
    }
}
