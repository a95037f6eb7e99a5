//! Reinforcement learning on Treasure Hunt (paper Section 5.2): PPO with
//! extrinsic and intrinsic value heads, the exploration bonuses (CB,
//! CB-noKL, RND, Dynamics, SimHash, none), the experiment over onsets and
//! seeds, and a speed benchmark.

pub mod bench;
pub mod config;
pub mod experiment;
pub mod experiment_config;
pub mod exploration;
pub mod gae;
pub mod gradcam;
pub mod policy;
pub mod ppo;
pub mod report;
pub mod reward_scale;
pub mod run_store;
pub mod surrogate;
