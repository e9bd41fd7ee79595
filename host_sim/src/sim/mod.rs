//! The host simulator: procedural worlds of analytic primitives with
//! deterministic procedural textures, smooth closed-loop trajectories, a
//! ray-casting renderer for any rig, and exact ground truth (omnidirectional
//! inverse depth, rig poses, surface samples), written in the public
//! OmniMVS layout by [`sequence`]; [`job`] is the whole run behind
//! `omnislam sim`.
//!
//! Frames: the world frame is metres with **y down** (like the rig frame of
//! DESIGN.md); the ground plane of `urban`/`indoor` is `y = +h` with the
//! rig's path at `y ≈ 0`; poses are `T_world_rig`.

pub mod beam;
pub mod cull;
pub mod grid;
pub mod ground_truth;
pub mod job;
pub mod noise;
pub mod ply;
pub mod rays;
pub mod realism;
pub mod render;
pub mod rigs;
pub mod rng;
pub mod scenes;
pub mod sequence;
pub mod shape;
pub mod texture;
pub mod trajectory;
pub mod world;

pub use job::{simulate, SimParams, SimReport};
pub use rays::RigRays;
pub use render::{render_rig, RenderOptions};
pub use scenes::{build as build_scene, Scene, SceneKind, SceneParams};
pub use sequence::Jolt;
pub use world::World;
