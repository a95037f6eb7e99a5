//! The crate's one error type.

use core::fmt;

/// Which of the agent's two networks an error is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// The policy blob (logits over the world's actions).
    Policy,
    /// The compressor blob (the CB posterior, whose KL is the bonus).
    Compressor,
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Role::Policy => "policy",
            Role::Compressor => "compressor",
        })
    }
}

/// Everything that can go wrong onboard. No variant allocates.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AgentError {
    /// cb-core rejected a blob or an input of the `role` network.
    #[error("{role} blob: {error}")]
    Core {
        /// Which network.
        role: Role,
        /// What cb-core said.
        error: cb_core::Error,
    },
    /// The policy blob has no policy head (a compressor given as a policy?).
    #[error("policy blob has no policy head (is it a compressor?)")]
    NoPolicyHead,
    /// The compressor blob has no posterior head (a policy given as a compressor?).
    #[error("compressor blob has no posterior (mu, sigma) head (is it a policy?)")]
    NoCompressorHead,
    /// The policy has another number of actions than the world.
    #[error("policy blob has {found} actions, the world has {expected}")]
    Actions {
        /// The world's actions.
        expected: usize,
        /// The policy's outputs.
        found: usize,
    },
    /// A network's input size differs from the frame size.
    #[error("{role} blob takes {found} inputs, the frames have {expected} pixels")]
    InputSize {
        /// Which network.
        role: Role,
        /// Pixels per frame.
        expected: usize,
        /// The blob's input length.
        found: usize,
    },
    /// A network has another precision than the one asked for.
    #[error(
        "{role} blob is {found}, but the agent runs {expected} (both blobs must have one precision)"
    )]
    Precision {
        /// Which network.
        role: Role,
        /// Precision asked for.
        expected: crate::precision::Precision,
        /// The blob's precision.
        found: crate::precision::Precision,
    },
    /// A scratch buffer is shorter than [`crate::Agent::scratch_f32`] or
    /// [`crate::Agent::scratch_i8`].
    #[error("{what} scratch holds {found} elements, {needed} needed")]
    Scratch {
        /// `"f32"` or `"i8"`.
        what: &'static str,
        /// Elements needed.
        needed: usize,
        /// Elements given.
        found: usize,
    },
    /// A setting of the agent or the link is out of range.
    #[error("invalid setting {name}: {reason}")]
    Setting {
        /// The setting.
        name: &'static str,
        /// Its range.
        reason: &'static str,
    },
    /// The world rejected an action or a buffer.
    #[error("world: {0}")]
    World(#[from] treasure_hunt::WorldError),
    /// A message did not fit the link's encoding buffer.
    #[error("link: message of kind {kind} does not fit the {capacity}-byte frame buffer")]
    Encode {
        /// The message kind.
        kind: &'static str,
        /// The buffer size.
        capacity: usize,
    },
    /// The byte sink failed (e.g. the host closed the semihosting file).
    #[error("link: the byte sink failed")]
    Sink,
}
