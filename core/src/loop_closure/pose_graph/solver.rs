//! The Levenberg–Marquardt loop of the pose graph: validation, the
//! reweighted normal equations in the envelope, steps, acceptance and
//! damping.

use super::envelope_cholesky::{layout, Envelope, BLOCK};
use super::kernel::RobustKernel;
use super::problem::{
    first_node_of_rows, EdgeKind, PoseGraphEdge, PoseGraphError, PoseGraphNode, PoseGraphOptions,
    PoseGraphReport, Termination, NODE_INDICES, NODE_REALS,
};
use super::residual::{edge_residual, linearise};
use crate::math::{Ldlt, Se3, So3};
use nalgebra::{Matrix6, Quaternion, UnitQuaternion, Vector3, Vector6};

/// Past this damping the loop gives up: no step lowers the cost.
const MAX_LAMBDA: f64 = 1e16;
/// Relative cost decrease that ends an intermediate stage of the graduated
/// loop kernel (the last stage uses the options' own tolerance).
const STAGE_FUNCTION_TOLERANCE: f64 = 1e-6;
/// The damping never falls below this.
const MIN_LAMBDA: f64 = 1e-15;
/// Floor of the diagonal that scales the damping (Marquardt's `diag(H)`),
/// so that a node whose edges are all down-weighted still gets damped.
const MIN_DIAGONAL: f64 = 1e-6;

/// Optimises the free nodes of a pose graph in place: robust
/// Levenberg–Marquardt on the edge residuals
/// `r = log(T_a_b⁻¹ · T_world_a⁻¹ · T_world_b)` weighted by their
/// information, poses perturbed on the right (`T ← T·exp(δ)`), the normal
/// equations factorised in their envelope (see the module documentation).
///
/// `reals` and `indices` are scratch of at least [`super::scratch_len`]
/// of the same nodes and edges. The poses left on return are the best
/// accepted estimate; whether it converged is in the report
/// ([`PoseGraphReport::converged`]), not an error. On an error nothing is
/// modified.
///
/// ```
/// use omnislam_core::loop_closure::pose_graph::*;
/// use omnislam_core::math::{Se3, Vector3, Vector6};
/// // A triangle: three nodes, two odometry edges, one loop edge back to
/// // the start; the odometry says 1 m steps, the loop says the third node
/// // is 2 m from the first. Node 0 fixes the gauge.
/// let step = Se3::exp(&Vector6::new(1.0, 0.0, 0.0, 0.0, 0.0, 0.0));
/// let node = |x: f64, fixed| PoseGraphNode {
///     T_world_kf: Se3::new(Default::default(), Vector3::new(x, 0.0, 0.0)),
///     fixed,
/// };
/// let mut nodes = [node(0.0, true), node(1.1, false), node(2.3, false)];
/// let info = isotropic_information(0.1, 0.01);
/// let edge = |kind, a, b, T_a_b| PoseGraphEdge { kind, a, b, T_a_b, information: info };
/// let edges = [
///     edge(EdgeKind::Odometry, 0, 1, step),
///     edge(EdgeKind::Odometry, 1, 2, step),
///     edge(EdgeKind::Loop, 0, 2, step * step),
/// ];
/// let need = scratch_len(&nodes, &edges)?;
/// let (mut reals, mut indices) = (vec![0.0; need.reals], vec![0; need.indices]);
/// let report = optimise_pose_graph(
///     &mut nodes, &edges, &PoseGraphOptions::default(), &mut reals, &mut indices)?;
/// assert!(report.converged());
/// assert!((nodes[2].T_world_kf.translation.x - 2.0).abs() < 1e-6);
/// # Ok::<(), PoseGraphError>(())
/// ```
pub fn optimise_pose_graph(
    nodes: &mut [PoseGraphNode],
    edges: &[PoseGraphEdge],
    options: &PoseGraphOptions,
    reals: &mut [f64],
    indices: &mut [usize],
) -> Result<PoseGraphReport, PoseGraphError> {
    validate(nodes, edges, options)?;
    let n = nodes.len();
    let needed_indices = NODE_INDICES * n;
    if indices.len() < needed_indices {
        return Err(PoseGraphError::IndexScratchTooShort {
            needed: needed_indices,
            got: indices.len(),
        });
    }
    let (first, rest) = indices.split_at_mut(n);
    let (offset, rest) = rest.split_at_mut(n);
    let parent = &mut rest[..n];
    first_node_of_rows(nodes, edges, first)?;
    let envelope = layout(first, offset);
    let needed_reals = envelope.saturating_add(NODE_REALS * n);
    if reals.len() < needed_reals {
        return Err(PoseGraphError::RealScratchTooShort {
            needed: needed_reals,
            got: reals.len(),
        });
    }
    check_connected(nodes, edges, parent)?;
    let (matrix, rest) = reals.split_at_mut(envelope);
    let (gradient, rest) = rest.split_at_mut(BLOCK * n);
    let (diagonal, rest) = rest.split_at_mut(BLOCK * n);
    let (step, rest) = rest.split_at_mut(BLOCK * n);
    let backup = &mut rest[..7 * n];
    let mut ws = Workspace {
        matrix: Envelope::new(first, offset, matrix),
        gradient,
        diagonal,
        step,
        backup,
    };
    let free_nodes = nodes.iter().filter(|k| !k.fixed).count();
    let mut report = PoseGraphReport {
        iterations: 0,
        accepted_steps: 0,
        initial_cost: 0.0,
        final_cost: 0.0,
        free_nodes,
        envelope,
        termination: Termination::NothingToOptimise,
    };
    if free_nodes == 0 {
        let cost = evaluate_cost(nodes, edges, options);
        report.initial_cost = cost;
        report.final_cost = cost;
    } else {
        run_graduated(nodes, edges, options, &mut ws, &mut report);
    }
    Ok(report)
}

/// The robust cost `½ Σ ρ(rᵀ Ω r)` of a graph at its current poses, with
/// the kernels of `options` (the quantity [`optimise_pose_graph`]
/// minimises). An edge naming a node that does not exist adds nothing.
pub fn pose_graph_cost(
    nodes: &[PoseGraphNode],
    edges: &[PoseGraphEdge],
    options: &PoseGraphOptions,
) -> f64 {
    evaluate_cost(nodes, edges, options)
}

/// The scratch of one optimisation, cut into named arrays.
struct Workspace<'s> {
    /// The damped normal matrix, then its factor.
    matrix: Envelope<'s>,
    /// `g = Σ w·Jᵀ Ω r` per node (zero for fixed nodes).
    gradient: &'s mut [f64],
    /// `max(H_rr, MIN_DIAGONAL)` of the undamped matrix.
    diagonal: &'s mut [f64],
    /// The step `δ = −(H + λ D)⁻¹ g`.
    step: &'s mut [f64],
    /// Poses before the step: quaternion `(i, j, k, w)`, translation.
    backup: &'s mut [f64],
}

fn finite_pose(t: &Se3) -> bool {
    t.rotation
        .quaternion()
        .coords
        .iter()
        .chain(t.translation.iter())
        .all(|v| v.is_finite())
}

/// Checks options, poses, indices, measurements and information, and that
/// some node is fixed.
fn validate(
    nodes: &[PoseGraphNode],
    edges: &[PoseGraphEdge],
    options: &PoseGraphOptions,
) -> Result<(), PoseGraphError> {
    let positive = |x: f64| x > 0.0 && x.is_finite();
    let non_negative = |x: f64| x >= 0.0 && x.is_finite();
    if !options.odometry_kernel.is_valid()
        || !options.loop_kernel.is_valid()
        || !positive(options.initial_lambda)
        || !non_negative(options.function_tolerance)
        || !non_negative(options.step_tolerance)
        || !non_negative(options.gradient_tolerance)
    {
        return Err(PoseGraphError::BadOptions);
    }
    for (node, k) in nodes.iter().enumerate() {
        if !finite_pose(&k.T_world_kf) {
            return Err(PoseGraphError::NonFiniteNode { node });
        }
    }
    for (edge, e) in edges.iter().enumerate() {
        if e.a >= nodes.len() || e.b >= nodes.len() {
            return Err(PoseGraphError::NodeIndex { edge });
        }
        if e.a == e.b {
            return Err(PoseGraphError::SelfEdge { edge });
        }
        if !finite_pose(&e.T_a_b) {
            return Err(PoseGraphError::NonFiniteMeasurement { edge });
        }
        let info = &e.information;
        let scale = info.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        let symmetric = (info - info.transpose())
            .iter()
            .all(|v| v.abs() <= 1e-9 * scale);
        // Ldlt rejects non-finite entries and non-positive pivots.
        if !symmetric || Ldlt::new(info).is_none() {
            return Err(PoseGraphError::BadInformation { edge });
        }
    }
    if !nodes.iter().any(|k| k.fixed) {
        return Err(PoseGraphError::NoFixedNode);
    }
    Ok(())
}

/// Union–find root of `i`, with path halving.
fn root(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

/// Joins the components of `a` and `b` (the lower root becomes the root:
/// deterministic).
fn unite(parent: &mut [usize], a: usize, b: usize) {
    let (ra, rb) = (root(parent, a), root(parent, b));
    if ra < rb {
        parent[rb] = ra;
    } else if rb < ra {
        parent[ra] = rb;
    }
}

/// Every free node must reach a fixed node through edges, or its part of
/// the graph floats (a singular system).
fn check_connected(
    nodes: &[PoseGraphNode],
    edges: &[PoseGraphEdge],
    parent: &mut [usize],
) -> Result<(), PoseGraphError> {
    for (i, p) in parent.iter_mut().enumerate() {
        *p = i;
    }
    // The fixed nodes are one rigid body: one component.
    let mut anchor = None;
    for (i, k) in nodes.iter().enumerate() {
        if k.fixed {
            match anchor {
                None => anchor = Some(i),
                Some(a) => unite(parent, a, i),
            }
        }
    }
    let Some(anchor) = anchor else {
        return Err(PoseGraphError::NoFixedNode);
    };
    for e in edges {
        unite(parent, e.a, e.b);
    }
    let anchor_root = root(parent, anchor);
    for node in 0..nodes.len() {
        if root(parent, node) != anchor_root {
            return Err(PoseGraphError::Disconnected { node });
        }
    }
    Ok(())
}

/// The kernel of an edge's kind.
fn kernel_of(options: &PoseGraphOptions, kind: EdgeKind) -> RobustKernel {
    match kind {
        EdgeKind::Odometry => options.odometry_kernel,
        EdgeKind::Loop => options.loop_kernel,
    }
}

/// `½ Σ ρ(rᵀ Ω r)` at the current poses.
fn evaluate_cost(
    nodes: &[PoseGraphNode],
    edges: &[PoseGraphEdge],
    options: &PoseGraphOptions,
) -> f64 {
    let mut sum = 0.0;
    for e in edges {
        let (Some(a), Some(b)) = (nodes.get(e.a), nodes.get(e.b)) else {
            continue;
        };
        let r = edge_residual(&a.T_world_kf, &b.T_world_kf, &e.T_a_b);
        let s = r.dot(&(e.information * r));
        sum += kernel_of(options, e.kind).evaluate(s).0;
    }
    0.5 * sum
}

/// Fills the reweighted normal equations `H = Σ w·Jᵀ Ω J`, `g = Σ w·Jᵀ Ω r`
/// at the current poses (a fixed node's block is the identity, its
/// gradient zero) and the damping diagonal; returns the cost there.
fn linearise_all(
    nodes: &[PoseGraphNode],
    edges: &[PoseGraphEdge],
    options: &PoseGraphOptions,
    ws: &mut Workspace<'_>,
) -> f64 {
    ws.matrix.clear();
    ws.gradient.fill(0.0);
    let mut sum = 0.0;
    for e in edges {
        let (a, b) = (&nodes[e.a], &nodes[e.b]);
        if a.fixed && b.fixed {
            let r = edge_residual(&a.T_world_kf, &b.T_world_kf, &e.T_a_b);
            sum += kernel_of(options, e.kind)
                .evaluate(r.dot(&(e.information * r)))
                .0;
            continue;
        }
        let lin = linearise(&a.T_world_kf, &b.T_world_kf, &e.T_a_b);
        let omega_r = e.information * lin.residual;
        let (rho, w) = kernel_of(options, e.kind).evaluate(lin.residual.dot(&omega_r));
        sum += rho;
        let w_omega = e.information * w;
        let w_omega_r = omega_r * w;
        for (node, j) in [(e.a, &lin.d_a), (e.b, &lin.d_b)] {
            if nodes[node].fixed {
                continue;
            }
            let jt = j.transpose();
            ws.matrix.add_block(node, node, &(jt * w_omega * j));
            let g: Vector6<f64> = jt * w_omega_r;
            for (dst, src) in ws.gradient[BLOCK * node..BLOCK * node + BLOCK]
                .iter_mut()
                .zip(g.iter())
            {
                *dst += src;
            }
        }
        if !a.fixed && !b.fixed {
            let (hi, j_hi, lo, j_lo) = if e.a > e.b {
                (e.a, &lin.d_a, e.b, &lin.d_b)
            } else {
                (e.b, &lin.d_b, e.a, &lin.d_a)
            };
            ws.matrix
                .add_block(hi, lo, &(j_hi.transpose() * w_omega * j_lo));
        }
    }
    for (k, node) in nodes.iter().enumerate() {
        if node.fixed {
            ws.matrix.add_block(k, k, &Matrix6::identity());
        }
    }
    for (r, d) in ws.diagonal.iter_mut().enumerate() {
        *d = ws.matrix.diagonal(r).max(MIN_DIAGONAL);
    }
    0.5 * sum
}

/// Largest gradient component.
fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0_f64, |m, x| m.max(x.abs()))
}

/// Damps the assembled matrix by `λ·D`, factorises it and solves for the
/// step; `false` when the damped matrix is not positive definite.
fn compute_step(nodes: &[PoseGraphNode], ws: &mut Workspace<'_>, lambda: f64) -> bool {
    for (r, &d) in ws.diagonal.iter().enumerate() {
        if !nodes[r / BLOCK].fixed {
            ws.matrix.add_diagonal(r, lambda * d);
        }
    }
    if ws.matrix.factor().is_err() {
        return false;
    }
    for (s, g) in ws.step.iter_mut().zip(ws.gradient.iter()) {
        *s = -g;
    }
    ws.matrix.solve(ws.step);
    ws.step.iter().all(|v| v.is_finite())
}

/// The decrease of the quadratic model, `½ δᵀ(λ D δ − g)`.
fn predicted_reduction(ws: &Workspace<'_>, lambda: f64) -> f64 {
    let mut sum = 0.0;
    for ((s, d), g) in ws
        .step
        .iter()
        .zip(ws.diagonal.iter())
        .zip(ws.gradient.iter())
    {
        sum += s * (lambda * d * s - g);
    }
    0.5 * sum
}

/// Saves the poses, then applies `T ← T·exp(δ)` to the free nodes.
fn apply_step(nodes: &mut [PoseGraphNode], ws: &mut Workspace<'_>) {
    for (k, node) in nodes.iter_mut().enumerate() {
        let b = &mut ws.backup[7 * k..7 * k + 7];
        b[..4].copy_from_slice(node.T_world_kf.rotation.quaternion().coords.as_slice());
        b[4..].copy_from_slice(node.T_world_kf.translation.as_slice());
        if !node.fixed {
            let d = Vector6::from_column_slice(&ws.step[BLOCK * k..BLOCK * k + BLOCK]);
            let t = node.T_world_kf * Se3::exp(&d);
            // Renormalised, so repeated steps do not drift off the unit sphere.
            let q = UnitQuaternion::new_normalize(*t.rotation.quaternion().quaternion());
            node.T_world_kf = Se3::new(So3::from_quaternion(q), t.translation);
        }
    }
}

/// Puts back the poses saved by [`apply_step`].
fn restore(nodes: &mut [PoseGraphNode], ws: &Workspace<'_>) {
    for (k, node) in nodes.iter_mut().enumerate() {
        let b = &ws.backup[7 * k..7 * k + 7];
        let q = Quaternion::new(b[3], b[0], b[1], b[2]);
        node.T_world_kf = Se3::new(
            So3::from_quaternion(UnitQuaternion::new_unchecked(q)),
            Vector3::new(b[4], b[5], b[6]),
        );
    }
}

/// Runs the loop once with the options' kernels or, with
/// [`PoseGraphOptions::graduated_loop_kernel`], once per stage of a
/// shrinking loop-kernel scale: from the largest initial Mahalanobis
/// distance of a loop edge (every loop then pulls as in least squares)
/// halving down to the kernel's own scale, each stage starting where the
/// last converged (graduated non-convexity). The report's costs are under
/// the options' own kernels.
fn run_graduated(
    nodes: &mut [PoseGraphNode],
    edges: &[PoseGraphEdge],
    options: &PoseGraphOptions,
    ws: &mut Workspace<'_>,
    report: &mut PoseGraphReport,
) {
    let target = match options.loop_kernel {
        RobustKernel::Huber { scale } | RobustKernel::Cauchy { scale }
            if options.graduated_loop_kernel =>
        {
            scale
        }
        _ => {
            run_levenberg_marquardt(nodes, edges, options, ws, report);
            return;
        }
    };
    let with_scale = |scale| match options.loop_kernel {
        RobustKernel::Huber { .. } => RobustKernel::Huber { scale },
        _ => RobustKernel::Cauchy { scale },
    };
    let mut largest = 0.0_f64;
    // Loops between two fixed nodes cannot move and do not count.
    for e in edges
        .iter()
        .filter(|e| e.kind == EdgeKind::Loop && !(nodes[e.a].fixed && nodes[e.b].fixed))
    {
        let r = edge_residual(&nodes[e.a].T_world_kf, &nodes[e.b].T_world_kf, &e.T_a_b);
        largest = largest.max(libm::sqrt(r.dot(&(e.information * r))));
    }
    let initial_cost = evaluate_cost(nodes, edges, options);
    let mut scale = largest.max(target);
    let mut stage = *options;
    loop {
        stage.loop_kernel = with_scale(scale);
        if scale > target {
            // An intermediate stage only needs to bring the next one near its
            // basin.
            stage.function_tolerance = options.function_tolerance.max(STAGE_FUNCTION_TOLERANCE);
        } else {
            stage.function_tolerance = options.function_tolerance;
        }
        stage.max_iterations = options.max_iterations.saturating_sub(report.iterations);
        run_levenberg_marquardt(nodes, edges, &stage, ws, report);
        // A stage that ran out of damping has settled as far as it can: the
        // next one goes on from there. Out of iterations, stop.
        if scale <= target || report.termination == Termination::MaxIterations {
            break;
        }
        scale = (0.5 * scale).max(target);
    }
    report.initial_cost = initial_cost;
    report.final_cost = evaluate_cost(nodes, edges, options);
}

/// The loop: solve, try, accept or reject, until a stop criterion holds.
/// A rejected step re-assembles the matrix at the same poses (the
/// factorisation overwrote it; keeping a copy would double the envelope).
fn run_levenberg_marquardt(
    nodes: &mut [PoseGraphNode],
    edges: &[PoseGraphEdge],
    options: &PoseGraphOptions,
    ws: &mut Workspace<'_>,
    report: &mut PoseGraphReport,
) {
    let mut iterations = 0;
    let mut lambda = options.initial_lambda;
    let mut nu = 2.0;
    let mut cost = linearise_all(nodes, edges, options, ws);
    report.initial_cost = cost;
    report.termination = loop {
        if max_abs(ws.gradient) <= options.gradient_tolerance {
            break Termination::GradientConverged;
        }
        if iterations >= options.max_iterations {
            break Termination::MaxIterations;
        }
        iterations += 1;
        report.iterations += 1;
        let accepted = if compute_step(nodes, ws, lambda) {
            if max_abs(ws.step) <= options.step_tolerance {
                break Termination::StepConverged;
            }
            let predicted = predicted_reduction(ws, lambda);
            apply_step(nodes, ws);
            let new_cost = evaluate_cost(nodes, edges, options);
            if new_cost < cost && predicted > 0.0 {
                let rho = (cost - new_cost) / predicted;
                let t = 2.0 * rho - 1.0;
                lambda = (lambda * (1.0 / 3.0_f64).max(1.0 - t * t * t)).max(MIN_LAMBDA);
                nu = 2.0;
                report.accepted_steps += 1;
                let decrease = cost - new_cost;
                let old = cost;
                cost = linearise_all(nodes, edges, options, ws);
                if decrease <= options.function_tolerance * old {
                    break Termination::CostConverged;
                }
                true
            } else {
                restore(nodes, ws);
                false
            }
        } else {
            false
        };
        if !accepted {
            lambda *= nu;
            nu *= 2.0;
            if lambda > MAX_LAMBDA {
                break Termination::DampingLimit;
            }
            linearise_all(nodes, edges, options, ws);
        }
    };
    report.final_cost = cost;
}
