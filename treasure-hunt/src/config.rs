//! The world's settings, its actions and its errors.

/// One of the five moves. Moving into a wall leaves the agent in place.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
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
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(tag = "kind", rename_all = "snake_case"))]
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

/// An onset name that [`Onset`]'s `FromStr` does not know.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("unknown onset (none, movement, location, or bernoulli:P with P in [0, 1])")]
pub struct UnknownOnset;

impl core::str::FromStr for Onset {
    type Err = UnknownOnset;

    /// `none`, `movement` and `location` (with their defaults) or
    /// `bernoulli:P`: the names of [`Onset::name`], used by every command.
    fn from_str(s: &str) -> Result<Self, UnknownOnset> {
        match s {
            "none" => Ok(Onset::None),
            "movement" => Ok(Onset::MOVEMENT),
            "location" => Ok(Onset::LOCATION),
            _ => {
                let p = s.strip_prefix("bernoulli:").ok_or(UnknownOnset)?;
                let p: f32 = p.parse().map_err(|_| UnknownOnset)?;
                if (0.0..=1.0).contains(&p) {
                    Ok(Onset::Bernoulli { p })
                } else {
                    Err(UnknownOnset)
                }
            }
        }
    }
}

/// The Random Box distraction: `min_boxes..=max_boxes` square boxes of
/// `size_px` pixels at uniformly random positions, each pixel receiving
/// additive `N(0, std)` noise, then clamped to [0, 1].
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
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

/// How the board is divided into rooms.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum Layout {
    /// One open room: every cell is free (the default).
    #[default]
    Open,
    /// Four rooms: a wall along the middle row and the middle column
    /// (`grid / 2`), each of its four arms with one doorway at its middle.
    /// Walls are drawn as full cells of [`WALL_VALUE`] and cannot be entered.
    FourRooms,
}

/// Pixel value of a wall cell.
pub const WALL_VALUE: f32 = 0.3;

/// Everything that defines a world; see the module documentation for the
/// defaults and why they were chosen.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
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
    /// Walls (default: none).
    pub layout: Layout,
    /// A new item appears at least this Manhattan distance, in cells, from
    /// the agent (default 0: anywhere but the agent's cell); where no free
    /// cell is that far, on any free cell.
    pub item_min_distance: u32,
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
            layout: Layout::Open,
            item_min_distance: 0,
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

    /// Whether cell `[row, col]` is a wall.
    pub fn is_wall(&self, [row, col]: [u32; 2]) -> bool {
        match self.layout {
            Layout::Open => false,
            Layout::FourRooms => {
                let m = self.grid / 2;
                // The doorways: the middle of each arm of the wall cross.
                let door = |v: u32| v == m / 2 || v == (m + self.grid) / 2;
                (row == m && !door(col)) || (col == m && !door(row))
            }
        }
    }

    /// Number of cells the agent can stand on.
    pub fn free_cells(&self) -> usize {
        (0..self.grid)
            .flat_map(|r| (0..self.grid).map(move |c| [r, c]))
            .filter(|&cell| !self.is_wall(cell))
            .count()
    }

    /// Check every setting.
    pub fn validate(&self) -> Result<(), WorldError> {
        let bad = |e: ConfigError| Err(WorldError::InvalidConfig(e));
        if !(2..=MAX_GRID).contains(&self.grid) {
            return bad(ConfigError::Grid(self.grid));
        }
        if !(1..=MAX_CELL_PX).contains(&self.cell_px) {
            return bad(ConfigError::CellPx(self.cell_px));
        }
        if !(self.visibility.is_finite() && self.visibility >= 0.0) {
            return bad(ConfigError::Visibility(self.visibility));
        }
        if self.episode_steps == 0 {
            return bad(ConfigError::EpisodeSteps);
        }
        match self.onset {
            Onset::None => {}
            Onset::Movement { still_steps: 0 } => return bad(ConfigError::StillSteps),
            // within `radius` of a corner on both axes covers every cell
            // once 2 * radius + 2 >= grid
            Onset::Location { radius } if 2 * u64::from(radius) + 2 >= u64::from(self.grid) => {
                return bad(ConfigError::Radius {
                    radius,
                    grid: self.grid,
                });
            }
            Onset::Bernoulli { p } if !(0.0..=1.0).contains(&p) => {
                return bad(ConfigError::Probability(p));
            }
            _ => {}
        }
        let b = self.boxes;
        if b.min_boxes == 0 || b.min_boxes > b.max_boxes || b.max_boxes > 64 {
            return bad(ConfigError::BoxCount {
                min: b.min_boxes,
                max: b.max_boxes,
            });
        }
        if b.size_px == 0 || b.size_px as usize > self.image_side() {
            return bad(ConfigError::BoxSize {
                size: b.size_px,
                side: self.image_side(),
            });
        }
        if !(b.std.is_finite() && b.std >= 0.0) {
            return bad(ConfigError::BoxStd(b.std));
        }
        if self.layout == Layout::FourRooms && self.grid < 5 {
            return bad(ConfigError::RoomsGrid(self.grid));
        }
        if u64::from(self.item_min_distance) > 2 * u64::from(self.grid - 1) {
            return bad(ConfigError::ItemDistance {
                distance: self.item_min_distance,
                grid: self.grid,
            });
        }
        Ok(())
    }
}

/// Largest board side, in cells: the visited set is a fixed bit set of
/// `MAX_GRID * MAX_GRID` bits, so a world needs no allocation.
pub const MAX_GRID: u32 = 64;
/// Largest cell side, in pixels.
pub const MAX_CELL_PX: u32 = 16;

/// Which setting of a [`WorldConfig`] is out of range.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// `grid` outside `2..=64`.
    #[error("grid {0} is not in 2..=64 cells")]
    Grid(u32),
    /// `cell_px` outside `1..=16`.
    #[error("cell_px {0} is not in 1..=16")]
    CellPx(u32),
    /// `visibility` negative or not finite.
    #[error("visibility {0} is not a distance")]
    Visibility(f32),
    /// `episode_steps` is 0.
    #[error("episode_steps must be at least 1")]
    EpisodeSteps,
    /// Movement onset with `still_steps = 0`.
    #[error("movement onset needs still_steps >= 1")]
    StillSteps,
    /// Location onset whose radius covers the board.
    #[error("location radius {radius} covers the whole {grid} x {grid} board")]
    Radius {
        /// The radius given.
        radius: u32,
        /// Board side.
        grid: u32,
    },
    /// Bernoulli onset with `p` outside [0, 1].
    #[error("bernoulli p {0} is not a probability")]
    Probability(f32),
    /// Box counts out of order or above 64.
    #[error("boxes {min}..={max} must satisfy 1 <= min <= max <= 64")]
    BoxCount {
        /// Fewest boxes.
        min: u32,
        /// Most boxes.
        max: u32,
    },
    /// Box side 0 or larger than the image.
    #[error("box size {size} px does not fit the {side} px image")]
    BoxSize {
        /// Box side.
        size: u32,
        /// Image side.
        side: usize,
    },
    /// Box noise std negative or not finite.
    #[error("box noise std {0} is not a standard deviation")]
    BoxStd(f32),
    /// Four rooms on a board too small for them.
    #[error("four rooms need a board of at least 5 x 5 cells, not {0}")]
    RoomsGrid(u32),
    /// An item distance no two cells of the board are apart.
    #[error("item_min_distance {distance} exceeds the {grid} x {grid} board's diameter")]
    ItemDistance {
        /// The distance given.
        distance: u32,
        /// Board side.
        grid: u32,
    },
    /// `n` worlds on `threads` threads, one of them 0.
    #[error("{worlds} worlds on {threads} threads: both must be at least 1")]
    Batch {
        /// Worlds asked for.
        worlds: usize,
        /// Threads asked for.
        threads: usize,
    },
}

/// What can go wrong when building or stepping a world.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum WorldError {
    /// A setting is out of range.
    #[error("invalid world configuration: {0}")]
    InvalidConfig(ConfigError),
    /// A stepping thread of a [`crate::VecWorld`] panicked.
    #[error("a world-stepping thread panicked")]
    ThreadPanicked,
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
    /// A step count at or past the episode's end.
    #[error("step {steps} is not inside an episode of {episode} steps")]
    StepsBeyondEpisode {
        /// The step count given.
        steps: u32,
        /// Steps per episode.
        episode: u32,
    },
}
