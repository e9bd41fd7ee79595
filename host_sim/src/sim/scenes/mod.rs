//! The procedural scenes: `urban` (a street loop around a city block),
//! `indoor` (a garage with large textureless walls) and `things` (random
//! objects around the rig, for depth evaluation). Each is a pure function of
//! its [`SceneParams`], so the same seed builds the same world. [`analytic`]
//! holds the small worlds of a few shapes that the depth and map tests and
//! benchmarks use.

pub mod analytic;
mod builder;
mod indoor;
mod things;
mod urban;

use super::trajectory::LoopRoute;
use super::world::World;
use serde::Serialize;
use std::fmt;
use std::str::FromStr;

/// Which scene to build.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SceneKind {
    /// A street canyon around a city block; a closed loop of
    /// `loop_length` metres.
    Urban,
    /// A garage: large textureless walls and floor, furniture-sized objects;
    /// a short loop.
    Indoor,
    /// Random objects of random size and texture around the rig.
    Things,
}

impl FromStr for SceneKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "urban" => Ok(Self::Urban),
            "indoor" => Ok(Self::Indoor),
            "things" => Ok(Self::Things),
            other => Err(format!("unknown scene `{other}` (urban, indoor, things)")),
        }
    }
}

impl fmt::Display for SceneKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Urban => "urban",
            Self::Indoor => "indoor",
            Self::Things => "things",
        })
    }
}

/// What a scene is built from.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SceneParams {
    /// The scene.
    pub kind: SceneKind,
    /// Seed of every random choice.
    pub seed: u64,
    /// Length of the route's centreline loop (metres); `None`: the scene's
    /// default (urban 320 m, indoor ≈ 40 m, things ≈ 6 m).
    pub loop_length: Option<f64>,
}

impl SceneParams {
    /// Parameters for `kind` with `seed` and the default loop length.
    pub fn new(kind: SceneKind, seed: u64) -> Self {
        Self {
            kind,
            seed,
            loop_length: None,
        }
    }
}

/// A built scene: the world, the route the rig drives, and facts about it.
#[derive(Clone, Debug)]
pub struct Scene {
    /// What it was built from.
    pub params: SceneParams,
    /// The world.
    pub world: World,
    /// The route (poses come from [`LoopRoute::poses`]).
    pub route: LoopRoute,
    /// Height of the ground below the route (world y of the ground plane,
    /// metres; `None` without a ground plane).
    pub ground_y: Option<f64>,
    /// The default distance between frames (metres).
    pub default_step: f64,
}

/// Builds the scene.
pub fn build(params: &SceneParams) -> Scene {
    match params.kind {
        SceneKind::Urban => urban::build(params),
        SceneKind::Indoor => indoor::build(params),
        SceneKind::Things => things::build(params),
    }
}
