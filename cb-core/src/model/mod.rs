//! A validated model borrowed from blob bytes, and its forward pass.

mod forward;
mod plan;

pub use forward::{Outputs, Posterior, Stage};

use crate::blob::{self, Architecture, Blob, Preprocess};
use crate::error::{Error, Result};
use crate::normalise::ObservationNormaliser;
use crate::observation::Observation;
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
        self.plan.sizes.input_len
    }

    /// Length of the trunk's flat feature vector.
    pub fn feature_len(&self) -> usize {
        self.plan.sizes.features
    }

    /// Size `K` of the latent, if the model has a compressor head.
    pub fn latent_len(&self) -> Option<usize> {
        self.plan.compressor.map(|(mu, _)| mu.outputs)
    }

    /// Number of trainable parameters (normaliser statistics excluded).
    pub fn params(&self) -> usize {
        self.plan.sizes.params
    }

    /// Multiply-accumulates of one forward pass through the trunk and all heads.
    pub fn macs(&self) -> usize {
        self.plan.sizes.macs
    }

    /// How many f32 of scratch one forward pass needs: two activation buffers,
    /// the packed-patch buffer of the largest convolution and the head outputs.
    pub fn scratch_len(&self) -> usize {
        // Cannot overflow: validation checked each term against the address
        // space, and their sum is bounded by a few times the largest one.
        forward::layout(&self.plan).map_or(usize::MAX, |l| l.total())
    }

    /// Run the whole network on one observation, using `scratch` (at least
    /// [`Model::scratch_len`] f32) for every intermediate value; the outputs
    /// borrow from it.
    ///
    /// Errors on a wrong observation length, a NaN or infinite input, short
    /// scratch, or a non-finite result.
    pub fn infer<'s, O: Observation + ?Sized>(
        &self,
        obs: &O,
        scratch: &'s mut [f32],
    ) -> Result<Outputs<'s>> {
        self.infer_traced(obs, scratch, &mut |_, _| {})
    }

    /// [`Model::infer`], handing every intermediate tensor to `trace` as it is
    /// computed: the normalised input, each layer's output, and each head's
    /// raw output (the sigma head before softplus). Used to calibrate int8
    /// quantisation on the exact f32 arithmetic of this crate.
    pub fn infer_traced<'s, O: Observation + ?Sized>(
        &self,
        obs: &O,
        scratch: &'s mut [f32],
        trace: &mut dyn FnMut(Stage, &[f32]),
    ) -> Result<Outputs<'s>> {
        forward::infer_traced(&self.plan, &self.normaliser(), obs, scratch, trace)
    }

    /// f32 scratch [`Model::bonuses`] needs for `n` observations: one pass's
    /// ([`Model::scratch_len`]) plus `n` feature vectors and `n` outputs of
    /// each compressor head (`usize::MAX` if that overflows).
    pub fn batch_scratch_len(&self, n: usize) -> usize {
        forward::batch_scratch_len(&self.plan, n).unwrap_or(usize::MAX)
    }

    /// The novelty bonus of each of `out.len()` observations, concatenated in
    /// `observations` (`f32` values or `u8` pixels): the same bits as that
    /// many [`Model::posterior`] calls. The trunk runs once per observation;
    /// the mu and sigma heads run for all of them together
    /// ([`crate::kernels::dense::forward_batch`]), so their weights (most of
    /// a compressor's bytes: 1.6 MB of the Atari one's 1.9 MB) are read from
    /// memory once per batch instead of once per observation.
    ///
    /// Errors as [`Model::posterior`] on the compressor's outputs (a model's
    /// policy and value heads, which `posterior` also runs and checks, are
    /// not run here), and [`Error::InputLength`] if `observations` is not
    /// `out.len()` observations long; after an error `out` may hold some of
    /// the bonuses.
    pub fn bonuses<T>(&self, observations: &[T], scratch: &mut [f32], out: &mut [f32]) -> Result<()>
    where
        [T]: Observation,
    {
        forward::bonuses(&self.plan, &self.normaliser(), observations, scratch, out)
    }

    /// The compressor's posterior and novelty bonus for one observation (see
    /// [`Model::infer`]); [`Error::NoCompressorHead`] for a policy-only model.
    pub fn posterior<'s, O: Observation + ?Sized>(
        &self,
        obs: &O,
        scratch: &'s mut [f32],
    ) -> Result<Posterior<'s>> {
        if self.plan.compressor.is_none() {
            return Err(Error::NoCompressorHead);
        }
        self.infer(obs, scratch)?
            .posterior
            .ok_or(Error::NoCompressorHead)
    }
}
