//! What a pose-graph optimisation is given and what it reports: nodes,
//! edges, options, the report, the typed errors and the scratch it needs.

use super::kernel::RobustKernel;
use crate::math::Se3;
use nalgebra::Matrix6;

/// One node of the graph: a keyframe's pose in the world.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseGraphNode {
    /// Keyframe (rig) → world (`p_world = T_world_kf · p_kf`, metres).
    pub T_world_kf: Se3,
    /// Not optimised: at least one node must be (the gauge; usually the
    /// first keyframe, whose pose defines the world).
    pub fixed: bool,
}

/// Where an edge's measurement comes from. The kind picks the robust kernel
/// ([`PoseGraphOptions::odometry_kernel`], [`PoseGraphOptions::loop_kernel`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum EdgeKind {
    /// From the odometry: consecutive keyframes, or covisible neighbours.
    Odometry,
    /// From the loop detector: a revisited place. May be false.
    Loop,
}

/// One edge: a measured relative pose `T_a_b` between nodes `a` and `b`
/// (the pose of `b` in the frame of `a`, `≈ T_world_a⁻¹ · T_world_b`) and
/// its information.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseGraphEdge {
    /// Odometry or loop.
    pub kind: EdgeKind,
    /// Index of node `a` into the nodes.
    pub a: usize,
    /// Index of node `b` into the nodes.
    pub b: usize,
    /// The measured `T_a_b` (b → a, metres).
    pub T_a_b: Se3,
    /// Information (inverse covariance) of the residual
    /// `log(T_a_b⁻¹ · T_world_a⁻¹ · T_world_b)`, ordered `[υ; ω]`
    /// (1/m², 1/(m·rad), 1/rad²). Symmetric positive definite.
    pub information: Matrix6<f64>,
}

/// The diagonal information of independent translation (metres) and
/// rotation (radians) errors with standard deviations `sigma_translation`
/// and `sigma_rotation`: `diag(1/σ_t², 1/σ_t², 1/σ_t², 1/σ_r², 1/σ_r², 1/σ_r²)`.
pub fn isotropic_information(sigma_translation: f64, sigma_rotation: f64) -> Matrix6<f64> {
    let wt = 1.0 / (sigma_translation * sigma_translation);
    let wr = 1.0 / (sigma_rotation * sigma_rotation);
    Matrix6::from_diagonal(&nalgebra::Vector6::new(wt, wt, wt, wr, wr, wr))
}

/// Settings of the Levenberg–Marquardt loop and the robust kernels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseGraphOptions {
    /// Kernel of the odometry edges (usually [`RobustKernel::None`]: the
    /// odometry is trusted, only its drift is corrected).
    pub odometry_kernel: RobustKernel,
    /// Kernel of the loop edges, so that a false loop does not wreck the
    /// graph.
    pub loop_kernel: RobustKernel,
    /// Graduated non-convexity for a robust loop kernel: solve first with
    /// the kernel's scale raised to the largest initial Mahalanobis distance
    /// of a loop edge, then halve it stage by stage down to its own. Without
    /// it, a correct loop whose drift is many times its own standard
    /// deviation lies where a redescending kernel (Cauchy) has all but let
    /// go of it, and the graph stays open; with it, the early stages close
    /// the loops that agree with the odometry and the later ones let go of
    /// those that do not. No effect with [`RobustKernel::None`].
    pub graduated_loop_kernel: bool,
    /// Most linear solves (accepted and rejected steps together, over all
    /// stages).
    pub max_iterations: usize,
    /// Initial damping `λ` (Marquardt's scaling: `H + λ·diag(H)`).
    pub initial_lambda: f64,
    /// Stop when an accepted step lowers the cost by less than this
    /// fraction of it.
    pub function_tolerance: f64,
    /// Stop when no component of a step exceeds this (metres or radians).
    pub step_tolerance: f64,
    /// Stop when no component of the gradient exceeds this.
    pub gradient_tolerance: f64,
}

impl Default for PoseGraphOptions {
    /// Plain least squares on the odometry, Cauchy with scale 3 (about the
    /// 90 % point of χ² with 6 degrees of freedom, √10.6) on the loops,
    /// reached gradually; at most 200 solves.
    fn default() -> Self {
        Self {
            odometry_kernel: RobustKernel::None,
            loop_kernel: RobustKernel::Cauchy { scale: 3.0 },
            graduated_loop_kernel: true,
            max_iterations: 200,
            initial_lambda: 1e-4,
            function_tolerance: 1e-10,
            step_tolerance: 1e-10,
            gradient_tolerance: 1e-10,
        }
    }
}

/// Why the Levenberg–Marquardt loop stopped. Every reason but
/// [`Termination::MaxIterations`] and [`Termination::DampingLimit`] is a
/// convergence (see [`PoseGraphReport::converged`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Termination {
    /// Every node is fixed: nothing was solved.
    NothingToOptimise,
    /// [`PoseGraphOptions::max_iterations`] solves were made.
    MaxIterations,
    /// The relative cost decrease fell below the function tolerance.
    CostConverged,
    /// The step fell below the step tolerance.
    StepConverged,
    /// The gradient fell below the gradient tolerance.
    GradientConverged,
    /// The damping grew past its limit without a step that lowers the cost.
    DampingLimit,
}

/// What one optimisation did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseGraphReport {
    /// Linear solves made (accepted and rejected steps).
    pub iterations: usize,
    /// Steps accepted.
    pub accepted_steps: usize,
    /// Robust cost `½ Σ ρ(rᵀ Ω r)` at the start (dimensionless).
    pub initial_cost: f64,
    /// Robust cost at the end.
    pub final_cost: f64,
    /// Nodes optimised.
    pub free_nodes: usize,
    /// Stored entries of the factorised system (its envelope): the part of
    /// the scratch that grows with the loops' spans.
    pub envelope: usize,
    /// Why the loop stopped.
    pub termination: Termination,
}

impl PoseGraphReport {
    /// Whether the loop stopped on a tolerance (or had nothing to do), not
    /// on its iteration or damping limit.
    pub fn converged(&self) -> bool {
        !matches!(
            self.termination,
            Termination::MaxIterations | Termination::DampingLimit
        )
    }
}

/// Why an optimisation was refused. Nothing is modified when one is
/// returned.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum PoseGraphError {
    /// An edge names a node that does not exist.
    NodeIndex {
        /// Index of the edge.
        edge: usize,
    },
    /// An edge joins a node to itself.
    SelfEdge {
        /// Index of the edge.
        edge: usize,
    },
    /// A node's pose is not finite.
    NonFiniteNode {
        /// Index of the node.
        node: usize,
    },
    /// An edge's measurement is not finite.
    NonFiniteMeasurement {
        /// Index of the edge.
        edge: usize,
    },
    /// An edge's information is not finite, not symmetric or not positive
    /// definite.
    BadInformation {
        /// Index of the edge.
        edge: usize,
    },
    /// No node is fixed: the whole graph could slide and turn freely (a
    /// 6-dof gauge freedom).
    NoFixedNode,
    /// A free node is joined to no fixed node by any chain of edges: its
    /// part of the graph has a gauge freedom of its own.
    Disconnected {
        /// Index of the (lowest such) node.
        node: usize,
    },
    /// The real-valued scratch is shorter than [`scratch_len`] says.
    RealScratchTooShort {
        /// Needed length.
        needed: usize,
        /// Given length.
        got: usize,
    },
    /// The index scratch is shorter than [`scratch_len`] says.
    IndexScratchTooShort {
        /// Needed length.
        needed: usize,
        /// Given length.
        got: usize,
    },
    /// An option is out of range (a kernel scale or the damping not
    /// positive and finite, a negative or non-finite tolerance).
    BadOptions,
}

/// Scratch lengths one optimisation needs: `reals` values of `f64` and
/// `indices` values of `usize`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ScratchLen {
    /// Length of the `f64` scratch.
    pub reals: usize,
    /// Length of the `usize` scratch.
    pub indices: usize,
}

/// Reals per node besides the envelope: gradient (6), damped diagonal (6),
/// step (6), pose backup (7).
pub(crate) const NODE_REALS: usize = 25;
/// Indices per node: first column node of its rows, offset of its rows in
/// the envelope, union–find parent.
pub(crate) const NODE_INDICES: usize = 3;

/// The first node whose columns the rows of node `k` reach in the lower
/// triangle of the normal equations: the lowest free neighbour of a free
/// node (itself when it has none below it, and for a fixed node).
pub(crate) fn first_node_of_rows(
    nodes: &[PoseGraphNode],
    edges: &[PoseGraphEdge],
    first: &mut [usize],
) -> Result<(), PoseGraphError> {
    for (k, f) in first.iter_mut().enumerate().take(nodes.len()) {
        *f = k;
    }
    for (edge, e) in edges.iter().enumerate() {
        if e.a >= nodes.len() || e.b >= nodes.len() {
            return Err(PoseGraphError::NodeIndex { edge });
        }
        if nodes[e.a].fixed || nodes[e.b].fixed {
            continue;
        }
        let (lo, hi) = if e.a < e.b { (e.a, e.b) } else { (e.b, e.a) };
        first[hi] = first[hi].min(lo);
    }
    Ok(())
}

/// Entries of the envelope that the rows of node `k` hold when they reach
/// back to node `first`: six rows, row `i` from column `6·first` to its
/// diagonal, `36·(k − first) + 21` in all.
pub(crate) const fn node_envelope(k: usize, first: usize) -> usize {
    36usize
        .saturating_mul(k.saturating_sub(first))
        .saturating_add(21)
}

/// The scratch one optimisation of this graph needs: the envelope of its
/// normal equations (`Σ_k 36·(k − f_k) + 21` reals, `f_k` the lowest free
/// neighbour of free node `k`, see the module documentation) plus
/// 25 reals per node, and 3 indices per node. Edges cost no scratch.
///
/// Takes `O(N·E)` time. Errors: [`PoseGraphError::NodeIndex`] for an edge
/// naming a node that does not exist.
pub fn scratch_len(
    nodes: &[PoseGraphNode],
    edges: &[PoseGraphEdge],
) -> Result<ScratchLen, PoseGraphError> {
    let n = nodes.len();
    // f_k needs a minimum per node and there is no slice here to hold them:
    // one scan of the edges per node, O(N·E) once per call (the solver keeps
    // f_k in its index scratch instead).
    let mut envelope = 0usize;
    for (edge, e) in edges.iter().enumerate() {
        if e.a >= n || e.b >= n {
            return Err(PoseGraphError::NodeIndex { edge });
        }
    }
    for k in 0..n {
        let mut first = k;
        if !nodes[k].fixed {
            for e in edges {
                if nodes[e.a].fixed || nodes[e.b].fixed {
                    continue;
                }
                if e.a == k && e.b < first {
                    first = e.b;
                } else if e.b == k && e.a < first {
                    first = e.a;
                }
            }
        }
        envelope = envelope.saturating_add(node_envelope(k, first));
    }
    Ok(ScratchLen {
        reals: envelope.saturating_add(n.saturating_mul(NODE_REALS)),
        indices: n.saturating_mul(NODE_INDICES),
    })
}

/// The most scratch any graph of `nodes` nodes can need, whatever its edges:
/// a full lower triangle (`18·N·(N − 1) + 21·N` reals) plus 25 reals per
/// node, and 3 indices per node. For sizing storage at compile time; a
/// chain with a few loops needs far less ([`scratch_len`]).
pub const fn max_scratch_len(nodes: usize) -> ScratchLen {
    let triangle = 18usize
        .saturating_mul(nodes)
        .saturating_mul(nodes.saturating_sub(1))
        .saturating_add(21usize.saturating_mul(nodes));
    ScratchLen {
        reals: triangle.saturating_add(nodes.saturating_mul(NODE_REALS)),
        indices: nodes.saturating_mul(NODE_INDICES),
    }
}
