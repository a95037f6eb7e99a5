//! The world's settings, its actions and its errors.

use serde::{Deserialize, Serialize};

/// One of the five moves. Moving into a wall leaves the agent in place.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Action {
    /// One row up.
    Up,
    /// One row down.
    Down,
    /// One column left.
    Left,
    /// One column right.
    Right,
    /// Stay in place.
    Stay,
}

impl Action {
    /// All actions, in index order (the policy's output order).
    pub const ALL: [Action; 5] = [
        Action::Up,
        Action::Down,
        Action::Left,
        Action::Right,
        Action::Stay,
    ];
    /// Number of actions.
    pub const COUNT: usize = 5;

    /// The action with policy index `i`.
    pub fn from_index(i: usize) -> Result<Self, WorldError> {
        Self::ALL
            .get(i)
            .copied()
            .ok_or(WorldError::BadAction { index: i })
    }

    /// This action's policy index.
    pub fn index(self) -> usize {
        self as usize
    }

    /// Row and column change.
    pub(crate) fn delta(self) -> [i64; 2] {
        match self {
            Action::Up => [-1, 0],
            Action::Down => [1, 0],
            Action::Left => [0, -1],
            Action::Right => [0, 1],
            Action::Stay => [0, 0],
        }
    }
}

/// When the Random Box distraction is drawn on a frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Onset {
    /// Never.
    None,
    /// The paper's movement condition: the agent has not changed cell for at
    /// least `still_steps` consecutive steps (staying, or walking into a wall).
    Movement {
        /// Steps without moving before the boxes appear (default 3).
        still_steps: u32,
    },
    /// The paper's location condition: the agent is within `radius` cells
    /// (Chebyshev distance) of any corner cell.
    Location {
        /// Distance to a corner (default 0: the corner cell itself; 1 adds
        /// the 2 x 2 block at each corner).
        radius: u32,
    },
    /// Independently on each frame with probability `p`.
    Bernoulli {
        /// Per-frame probability.
        p: f32,
    },
}

impl Onset {
    /// The movement condition with its default `still_steps = 3`.
    pub const MOVEMENT: Onset = Onset::Movement { still_steps: 3 };
    /// The location condition with its default `radius = 0`: the four
    /// corner cells (4 of the default board's 36).
    pub const LOCATION: Onset = Onset::Location { radius: 0 };

    /// A short name for files and tables: `none`, `movement`, `location`,
    /// `bernoulli`.
    pub fn name(&self) -> &'static str {
        match self {
            Onset::None => "none",
            Onset::Movement { .. } => "movement",
            Onset::Location { .. } => "location",
            Onset::Bernoulli { .. } => "bernoulli",
        }
    }
}

/// The Random Box distraction: `min_boxes..=max_boxes` square boxes of
/// `size_px` pixels at uniformly random positions, each pixel receiving
/// additive `N(0, std)` noise, then clamped to [0, 1].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BoxDistraction {
    /// Fewest boxes on a distracted frame (default 1).
    pub min_boxes: u32,
    /// Most boxes on a distracted frame (default 4).
    pub max_boxes: u32,
    /// Side of a box in pixels (default 6, one and a half cells).
    pub size_px: u32,
    /// Standard deviation of the pixel noise (default 0.3, the paper's).
    pub std: f32,
}

impl Default for BoxDistraction {
    fn default() -> Self {
        Self {
            min_boxes: 1,
            max_boxes: 4,
            size_px: 6,
            std: 0.3,
        }
    }
}

/// Everything that defines a world; see the module documentation for the
/// defaults and why they were chosen.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WorldConfig {
    /// Cells per side of the square board (default 6).
    pub grid: u32,
    /// Pixels per cell side (default 4, so a 24 x 24 image).
    pub cell_px: u32,
    /// The item is drawn while the agent's cell is within this Euclidean
    /// distance, in cells, of the item's cell (default 2.0).
    pub visibility: f32,
    /// Steps per episode (default 3,000, the paper's).
    pub episode_steps: u32,
    /// When the distraction appears (default: none).
    pub onset: Onset,
    /// What the distraction looks like.
    pub boxes: BoxDistraction,
}

impl Default for WorldConfig {
    fn default() -> Self {
        Self {
            grid: 6,
            cell_px: 4,
            visibility: 2.0,
            episode_steps: 3000,
            onset: Onset::None,
            boxes: BoxDistraction::default(),
        }
    }
}

impl WorldConfig {
    /// Side of the rendered image in pixels.
    pub fn image_side(&self) -> usize {
        self.grid as usize * self.cell_px as usize
    }

    /// Pixels in one observation (one channel).
    pub fn obs_len(&self) -> usize {
        self.image_side() * self.image_side()
    }

    /// Number of cells on the board.
    pub fn cells(&self) -> usize {
        self.grid as usize * self.grid as usize
    }

    /// Check every setting.
    pub fn validate(&self) -> Result<(), WorldError> {
        let bad = |reason: String| Err(WorldError::InvalidConfig { reason });
        if !(2..=64).contains(&self.grid) {
            return bad(format!("grid {} is not in 2..=64 cells", self.grid));
        }
        if !(1..=16).contains(&self.cell_px) {
            return bad(format!("cell_px {} is not in 1..=16", self.cell_px));
        }
        if !(self.visibility.is_finite() && self.visibility >= 0.0) {
            return bad(format!("visibility {} is not a distance", self.visibility));
        }
        if self.episode_steps == 0 {
            return bad("episode_steps must be at least 1".into());
        }
        match self.onset {
            Onset::None => {}
            Onset::Movement { still_steps: 0 } => {
                return bad("movement onset needs still_steps >= 1".into());
            }
            Onset::Location { radius } if radius >= self.grid => {
                return bad(format!(
                    "location radius {radius} covers the whole {} x {} board",
                    self.grid, self.grid
                ));
            }
            Onset::Bernoulli { p } if !(0.0..=1.0).contains(&p) => {
                return bad(format!("bernoulli p {p} is not a probability"));
            }
            _ => {}
        }
        let b = self.boxes;
        if b.min_boxes == 0 || b.min_boxes > b.max_boxes || b.max_boxes > 64 {
            return bad(format!(
                "boxes {}..={} must satisfy 1 <= min <= max <= 64",
                b.min_boxes, b.max_boxes
            ));
        }
        if b.size_px == 0 || b.size_px as usize > self.image_side() {
            return bad(format!(
                "box size {} px does not fit the {} px image",
                b.size_px,
                self.image_side()
            ));
        }
        if !(b.std.is_finite() && b.std >= 0.0) {
            return bad(format!(
                "box noise std {} is not a standard deviation",
                b.std
            ));
        }
        Ok(())
    }
}

/// What can go wrong when building or stepping a world.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WorldError {
    /// A setting is out of range.
    #[error("invalid world configuration: {reason}")]
    InvalidConfig {
        /// Which setting and why.
        reason: String,
    },
    /// An action index outside `0..5`.
    #[error("action index {index} is not one of the 5 actions")]
    BadAction {
        /// The index given.
        index: usize,
    },
    /// A buffer of the wrong size.
    #[error("{what}: expected {expected} values, got {found}")]
    WrongLength {
        /// Which buffer.
        what: &'static str,
        /// The size it must have.
        expected: usize,
        /// The size it had.
        found: usize,
    },
    /// A cell outside the board.
    #[error("cell ({row}, {col}) is outside the {grid} x {grid} board")]
    OffBoard {
        /// Row.
        row: u32,
        /// Column.
        col: u32,
        /// Board side.
        grid: u32,
    },
}
