//! The Curiosity-Bottleneck network on burn, built from the same
//! [`Architecture`] a cb-core blob carries: a conv/dense trunk, the Gaussian
//! compressor head (mu and softplus sigma), optional policy and value heads, and
//! the variational predictor `q(y|z)` used only in training.

use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{Linear, LinearConfig, PaddingConfig2d};
use burn::prelude::*;
use burn::tensor::activation;
use cb_core::TensorSlot;
use cb_core::blob::{Activation, Architecture, Layer};

use crate::conv_gemm::{self, ConvGeometry, ConvKernel};
use crate::error::TrainError;

/// The CB network. `decoder` is `q_phi(y|z)`: it maps a latent sample to the
/// target's parameters (one mean for a Gaussian target, one logit per class for
/// a categorical one) and is not exported, because the bonus does not need it.
#[derive(Module, Debug)]
pub struct CbNet {
    /// Convolutions of the trunk, in order.
    pub convs: Vec<Conv2d>,
    /// Dense layers of the trunk, in order.
    pub denses: Vec<Linear>,
    /// Compressor mean head.
    pub mu: Option<Linear>,
    /// Compressor sigma head (pre-softplus).
    pub sigma: Option<Linear>,
    /// Policy-logits head.
    pub policy: Option<Linear>,
    /// Value head.
    pub value: Option<Linear>,
    /// `q(y|z)`, on the latent.
    pub decoder: Option<Linear>,
    /// The architecture this network was built from.
    #[module(skip)]
    pub arch: Architecture,
    /// What computes the convolutions ([`ConvKernel::Gemm`] unless set).
    #[module(skip)]
    pub conv_kernel: ConvKernel,
}

/// Activations between layers: rank 4 before Flatten, rank 2 after.
enum Act {
    Image(Tensor<4>),
    Flat(Tensor<2>),
}

/// `act` as `[batch, F]`.
fn flat(act: Act) -> Tensor<2> {
    match act {
        Act::Flat(x) => x,
        Act::Image(x) => x.flatten(1, 3),
    }
}

impl CbNet {
    /// Build a randomly initialised network (burn's default initialisers) for
    /// `arch`, with a decoder of `decoder_out` outputs when given. Errors are
    /// cb-core's own validation errors, so anything built here can be exported.
    pub fn new(
        arch: &Architecture,
        decoder_out: Option<usize>,
        device: &Device,
    ) -> Result<Self, TrainError> {
        let slots = cb_core::tensor_slots(arch)?;
        let mut convs = Vec::new();
        let mut denses = Vec::new();
        let shape_of = |slot: TensorSlot| {
            slots
                .iter()
                .find(|s| s.slot == slot)
                .map(|s| s.shape.clone())
                .ok_or(TrainError::Internal("cb-core listed no such tensor slot"))
        };
        let mut channels = usize::from(arch.input.channels);
        for (i, layer) in arch.layers.iter().enumerate() {
            match *layer {
                Layer::Conv2d {
                    out_channels,
                    kernel,
                    stride,
                    padding,
                } => {
                    let [ph, pw] = padding.map(usize::from);
                    let conv = Conv2dConfig::new(
                        [channels, usize::from(out_channels)],
                        kernel.map(usize::from),
                    )
                    .with_stride(stride.map(usize::from))
                    .with_padding(PaddingConfig2d::Explicit(ph, pw, ph, pw))
                    .init(device);
                    channels = usize::from(out_channels);
                    convs.push(conv);
                }
                Layer::Dense { out } => {
                    let index = u8::try_from(i).map_err(|_| TrainError::Internal("layer index"))?;
                    let input = shape_of(TensorSlot::LayerWeight(index))?[0];
                    denses.push(LinearConfig::new(input, out as usize).init(device));
                }
                Layer::Flatten | Layer::Activation(_) => {}
            }
        }
        let features = [
            TensorSlot::MuWeight,
            TensorSlot::PolicyWeight,
            TensorSlot::ValueWeight,
        ]
        .into_iter()
        .find_map(|slot| shape_of(slot).ok())
        .map(|shape| shape[0])
        .ok_or(TrainError::Internal("architecture has no head"))?;
        let heads = arch.heads;
        let lin =
            |out: Option<u16>| out.map(|o| LinearConfig::new(features, o.into()).init(device));
        Ok(Self {
            convs,
            denses,
            mu: lin(heads.latent),
            sigma: lin(heads.latent),
            policy: lin(heads.policy_actions),
            value: lin(heads.value_outputs),
            decoder: match (heads.latent, decoder_out) {
                (Some(k), Some(out)) => Some(LinearConfig::new(k.into(), out).init(device)),
                _ => None,
            },
            arch: arch.clone(),
            conv_kernel: ConvKernel::default(),
        })
    }

    /// This network with its convolutions computed by `kernel` (the same
    /// function up to f32 summation order; see [`crate::conv_gemm`]).
    pub fn with_conv_kernel(mut self, kernel: ConvKernel) -> Self {
        self.conv_kernel = kernel;
        self
    }

    /// [`CbNet::new`] with burn's generator seeded by `seed` (see
    /// [`seeded`]).
    pub fn new_seeded(
        arch: &Architecture,
        decoder_out: Option<usize>,
        device: &Device,
        seed: u64,
    ) -> Result<Self, TrainError> {
        seeded(device, seed, || Self::new(arch, decoder_out, device))
    }

    /// The trunk's flat features for a batch of normalised observations
    /// `[batch, C, H, W]` -> `[batch, F]`.
    pub fn features(&self, x: Tensor<4>) -> Tensor<2> {
        flat(self.apply_layers(Act::Image(x), 0, self.arch.layers.len()))
    }

    /// The trunk's last image-shaped activation `[batch, C', H', W']`: the
    /// layers before the first Flatten (the convolutions and their
    /// activations), what Grad-CAM attributes to.
    pub fn conv_maps(&self, x: Tensor<4>) -> Tensor<4> {
        match self.apply_layers(Act::Image(x), 0, self.flatten_index()) {
            Act::Image(x) => x,
            // no Dense or Flatten runs before the flatten index
            Act::Flat(x) => x.unsqueeze_dims(&[2, 3]),
        }
    }

    /// The features from [`CbNet::conv_maps`]'s output: the layers from the
    /// first Flatten on (`features(x) == features_from_maps(conv_maps(x))`).
    pub fn features_from_maps(&self, maps: Tensor<4>) -> Tensor<2> {
        let from = self.flatten_index();
        flat(self.apply_layers(Act::Image(maps), from, self.arch.layers.len()))
    }

    /// Index of the first Flatten layer (the number of layers without one).
    fn flatten_index(&self) -> usize {
        self.arch
            .layers
            .iter()
            .position(|l| matches!(l, Layer::Flatten))
            .unwrap_or(self.arch.layers.len())
    }

    /// Run layers `from..to` of the architecture on `act`.
    fn apply_layers(&self, mut act: Act, from: usize, to: usize) -> Act {
        let before = &self.arch.layers[..from];
        let mut ci = before
            .iter()
            .filter(|l| matches!(l, Layer::Conv2d { .. }))
            .count();
        let mut di = before
            .iter()
            .filter(|l| matches!(l, Layer::Dense { .. }))
            .count();
        for layer in &self.arch.layers[from..to] {
            act = match (layer, act) {
                (
                    Layer::Conv2d {
                        kernel,
                        stride,
                        padding,
                        ..
                    },
                    Act::Image(x),
                ) => {
                    ci += 1;
                    let conv = &self.convs[ci - 1];
                    Act::Image(match self.conv_kernel {
                        ConvKernel::Burn => conv.forward(x),
                        ConvKernel::Gemm => conv_gemm::conv2d(
                            conv,
                            ConvGeometry {
                                kernel: kernel.map(usize::from),
                                stride: stride.map(usize::from),
                                padding: padding.map(usize::from),
                            },
                            x,
                        ),
                    })
                }
                (Layer::Dense { .. }, Act::Flat(x)) => {
                    di += 1;
                    Act::Flat(self.denses[di - 1].forward(x))
                }
                (Layer::Flatten, Act::Image(x)) => Act::Flat(x.flatten(1, 3)),
                (Layer::Activation(a), Act::Image(x)) => Act::Image(apply4(*a, x)),
                (Layer::Activation(a), Act::Flat(x)) => Act::Flat(apply2(*a, x)),
                (_, other) => other,
            };
        }
        act
    }

    /// Posterior parameters `(mu, pre_sigma)`, each `[batch, K]`; `None` without a
    /// compressor head.
    pub fn posterior(&self, features: Tensor<2>) -> Option<(Tensor<2>, Tensor<2>)> {
        match (&self.mu, &self.sigma) {
            (Some(mu), Some(sigma)) => {
                Some((mu.forward(features.clone()), sigma.forward(features)))
            }
            _ => None,
        }
    }
}

/// Build a module with burn's (process-wide) generator seeded by `seed`,
/// reproducibly even when other threads build modules at the same time:
/// seeding, building and materialising every lazily initialised parameter
/// happen under one lock. Every seeded module of the trainer is built
/// through here, so a run's weights do not depend on thread timing.
pub fn seeded<M: Module>(
    device: &Device,
    seed: u64,
    build: impl FnOnce() -> Result<M, TrainError>,
) -> Result<M, TrainError> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _guard = LOCK
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    device.seed(seed);
    let module = build()?;
    module.visit(&mut Materialise);
    Ok(module)
}

/// Forces every lazily initialised parameter to draw its values now.
struct Materialise;

impl burn::module::ModuleVisitor for Materialise {
    fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<Tensor<D>>) {
        let _ = param.val();
    }
}

fn apply4(a: Activation, x: Tensor<4>) -> Tensor<4> {
    match a {
        Activation::Identity => x,
        Activation::Relu => activation::relu(x),
        Activation::LeakyRelu { slope } => crate::activation::leaky_relu(x, slope),
    }
}

fn apply2(a: Activation, x: Tensor<2>) -> Tensor<2> {
    match a {
        Activation::Identity => x,
        Activation::Relu => activation::relu(x),
        Activation::LeakyRelu { slope } => crate::activation::leaky_relu(x, slope),
    }
}
