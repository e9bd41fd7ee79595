//! Pose-graph optimisation against ground truth: a drifting loop closed by
//! its loop edges, a false loop under the robust kernel, exact data, the
//! gauge, typed errors and a 500-node graph within its stated scratch.

extern crate std;

use super::*;
use crate::math::{Rng, Se3, So3};
use nalgebra::{Vector3, Vector6};
use std::vec;
use std::vec::Vec;

/// Noise drawn on every measurement (standard deviations: metres, radians).
const NOISE_T: f64 = 0.02;
const NOISE_R: f64 = 0.002;
/// The standard deviations the edges' information claims: the noise plus
/// room for the odometry's drift (0.005 rad per edge in the synthetic loop),
/// so that the information is honest about what the odometry does.
const SIGMA_T: f64 = 0.05;
const SIGMA_R: f64 = 0.01;

/// Ground truth: `n` keyframes on a circle of radius `radius` (metres) in
/// the x–y plane, heading along the tangent, with a gentle wave in height
/// and pitch so the problem is 3-D; `laps` turns in all, each lap 1.5 m
/// further out than the last (a second lane).
fn circle(n: usize, per_lap: usize, radius: f64) -> Vec<Se3> {
    (0..n)
        .map(|k| {
            let theta = 2.0 * core::f64::consts::PI * k as f64 / per_lap as f64;
            let r = radius + 1.5 * (k / per_lap) as f64;
            let p = Vector3::new(
                r * libm::cos(theta),
                r * libm::sin(theta),
                0.5 * libm::sin(3.0 * theta),
            );
            let yaw = So3::exp(&Vector3::new(
                0.0,
                0.0,
                theta + core::f64::consts::FRAC_PI_2,
            ));
            let pitch = So3::exp(&Vector3::new(0.0, 0.05 * libm::cos(3.0 * theta), 0.0));
            Se3::new(yaw * pitch, p)
        })
        .collect()
}

/// A small random perturbation `exp(ξ)` with independent normal components.
fn noise(rng: &mut Rng, sigma_t: f64, sigma_r: f64) -> Se3 {
    let mut xi = Vector6::zeros();
    for i in 0..3 {
        xi[i] = sigma_t * rng.normal();
        xi[i + 3] = sigma_r * rng.normal();
    }
    Se3::exp(&xi)
}

/// Odometry edges `k → k+1` from the truth with noise and a yaw bias of
/// `yaw_bias` radians per edge (a drift), and the nodes chained from them
/// (node 0 at the truth, fixed).
fn drifting_chain(
    truth: &[Se3],
    yaw_bias: f64,
    rng: &mut Rng,
) -> (Vec<PoseGraphNode>, Vec<PoseGraphEdge>) {
    let info = isotropic_information(SIGMA_T, SIGMA_R);
    let bias = Se3::exp(&Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, yaw_bias));
    let mut edges = Vec::new();
    for k in 0..truth.len() - 1 {
        let T_a_b = truth[k].inverse() * truth[k + 1] * noise(rng, NOISE_T, NOISE_R) * bias;
        edges.push(PoseGraphEdge {
            kind: EdgeKind::Odometry,
            a: k,
            b: k + 1,
            T_a_b,
            information: info,
        });
    }
    let mut nodes = vec![PoseGraphNode {
        T_world_kf: truth[0],
        fixed: true,
    }];
    for e in &edges {
        let last = nodes[nodes.len() - 1].T_world_kf;
        nodes.push(PoseGraphNode {
            T_world_kf: last * e.T_a_b,
            fixed: false,
        });
    }
    (nodes, edges)
}

/// A loop edge between `a` and `b` from the truth, with odometry-sized noise.
fn loop_edge(truth: &[Se3], a: usize, b: usize, rng: &mut Rng) -> PoseGraphEdge {
    PoseGraphEdge {
        kind: EdgeKind::Loop,
        a,
        b,
        T_a_b: truth[a].inverse() * truth[b] * noise(rng, NOISE_T, NOISE_R),
        information: isotropic_information(SIGMA_T, SIGMA_R),
    }
}

/// RMS position error against the truth (metres); no alignment, since node
/// 0 is fixed at the truth.
fn ate(nodes: &[PoseGraphNode], truth: &[Se3]) -> f64 {
    let sum: f64 = nodes
        .iter()
        .zip(truth)
        .map(|(n, t)| (n.T_world_kf.translation - t.translation).norm_squared())
        .sum();
    libm::sqrt(sum / nodes.len() as f64)
}

/// Largest position difference between two solutions (metres).
fn max_position_difference(a: &[PoseGraphNode], b: &[PoseGraphNode]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x.T_world_kf.translation - y.T_world_kf.translation).norm())
        .fold(0.0, f64::max)
}

/// Runs the optimiser with exactly [`scratch_len`] of scratch.
fn optimise(
    nodes: &mut [PoseGraphNode],
    edges: &[PoseGraphEdge],
    options: &PoseGraphOptions,
) -> Result<PoseGraphReport, PoseGraphError> {
    let need = scratch_len(nodes, edges)?;
    let mut reals = vec![f64::NAN; need.reals];
    let mut indices = vec![usize::MAX; need.indices];
    optimise_pose_graph(nodes, edges, options, &mut reals, &mut indices)
}

/// The synthetic loop: 60 keyframes on a 20 m circle, odometry with noise
/// and 0.005 rad of yaw drift per edge, three loop edges at the closure.
fn synthetic_loop() -> (Vec<Se3>, Vec<PoseGraphNode>, Vec<PoseGraphEdge>) {
    synthetic_loop_with_drift(0.005)
}

/// [`synthetic_loop`] with `yaw_bias` radians of drift per edge.
fn synthetic_loop_with_drift(yaw_bias: f64) -> (Vec<Se3>, Vec<PoseGraphNode>, Vec<PoseGraphEdge>) {
    let truth = circle(60, 60, 20.0);
    let mut rng = Rng::new(1);
    let (nodes, mut edges) = drifting_chain(&truth, yaw_bias, &mut rng);
    // Both orientations of an edge, to exercise either triangle of H.
    edges.push(loop_edge(&truth, 59, 0, &mut rng));
    edges.push(loop_edge(&truth, 1, 58, &mut rng));
    edges.push(loop_edge(&truth, 57, 2, &mut rng));
    (truth, nodes, edges)
}

#[test]
fn a_drifting_circle_of_60_keyframes_closes_from_3_5_m_ate_to_under_0_25_m() {
    let (truth, mut nodes, edges) = synthetic_loop();
    let before = ate(&nodes, &truth);
    let report = optimise(&mut nodes, &edges, &PoseGraphOptions::default()).unwrap();
    let after = ate(&nodes, &truth);
    std::println!(
        "synthetic loop (60 kf, r = 20 m, 0.005 rad/edge yaw drift, 3 loop edges): \
         ATE {before:.3} m -> {after:.3} m ({:.0}x), {} solves ({} accepted), \
         cost {:.1} -> {:.2}, {:?}, scratch {} reals + {} indices (envelope {})",
        before / after,
        report.iterations,
        report.accepted_steps,
        report.initial_cost,
        report.final_cost,
        report.termination,
        scratch_len(&nodes, &edges).unwrap().reals,
        scratch_len(&nodes, &edges).unwrap().indices,
        report.envelope,
    );
    assert!(report.converged(), "{report:?}");
    assert!(before > 3.0, "the drift must be large: ATE {before} m");
    assert!(after < 0.25, "ATE after {after} m");
    assert!(before / after > 15.0, "ATE {before} -> {after}");
    assert!(report.final_cost < 0.1 * report.initial_cost);
    assert_eq!(report.free_nodes, 59);
    // Without false loops the robust solution is the least-squares one: the
    // ATE left is the model's (a bent odometry), not the kernel's.
    let (_, mut least_squares, _) = synthetic_loop();
    let options = PoseGraphOptions {
        loop_kernel: RobustKernel::None,
        ..PoseGraphOptions::default()
    };
    optimise(&mut least_squares, &edges, &options).unwrap();
    let shift = max_position_difference(&nodes, &least_squares);
    std::println!(
        "least squares on the same graph: ATE {:.3} m, at most {shift:.4} m from the robust one",
        ate(&least_squares, &truth)
    );
    assert!(shift < 0.01, "{shift} m");
    // The optimum: the gradient of the cost is (numerically) zero, so a
    // second run from it stops at once.
    let again = optimise(&mut nodes, &edges, &PoseGraphOptions::default()).unwrap();
    assert!(again.accepted_steps <= 1, "{again:?}");
    assert!((again.final_cost - report.final_cost).abs() <= 1e-9 * report.final_cost);
}

#[test]
fn without_loop_edges_the_drift_stays() {
    // The odometry alone is already consistent: the optimiser has nothing
    // to correct, so the ATE stays where the chained odometry put it.
    let (truth, mut nodes, edges) = synthetic_loop();
    let before = ate(&nodes, &truth);
    let odometry: Vec<PoseGraphEdge> = edges
        .iter()
        .copied()
        .filter(|e| e.kind == EdgeKind::Odometry)
        .collect();
    let report = optimise(&mut nodes, &odometry, &PoseGraphOptions::default()).unwrap();
    assert!(report.initial_cost < 1e-18, "{report:?}");
    assert!((ate(&nodes, &truth) - before).abs() < 1e-9);
}

#[test]
fn a_false_loop_is_ignored_with_the_cauchy_kernel_and_wrecks_the_graph_without() {
    let (truth, nodes, edges) = synthetic_loop();
    // The reference: the graph without the false loop.
    let mut reference = nodes.clone();
    optimise(&mut reference, &edges, &PoseGraphOptions::default()).unwrap();
    // A false loop: keyframes 15 and 45, 40 m apart across the circle,
    // claimed to be at the same place, 90° apart.
    let mut with_false = edges.clone();
    with_false.push(PoseGraphEdge {
        kind: EdgeKind::Loop,
        a: 15,
        b: 45,
        T_a_b: Se3::exp(&Vector6::new(0.5, -0.3, 0.0, 0.0, 0.0, 1.57)),
        information: isotropic_information(SIGMA_T, SIGMA_R),
    });
    let mut robust = nodes.clone();
    let report = optimise(&mut robust, &with_false, &PoseGraphOptions::default()).unwrap();
    assert!(report.converged(), "{report:?}");
    let robust_shift = max_position_difference(&robust, &reference);
    let mut plain = nodes.clone();
    let options = PoseGraphOptions {
        loop_kernel: RobustKernel::None,
        ..PoseGraphOptions::default()
    };
    optimise(&mut plain, &with_false, &options).unwrap();
    let plain_shift = max_position_difference(&plain, &reference);
    // Huber bounds the false loop's pull but does not let go of it.
    let mut huber = nodes.clone();
    let options = PoseGraphOptions {
        loop_kernel: RobustKernel::Huber { scale: 3.0 },
        ..PoseGraphOptions::default()
    };
    optimise(&mut huber, &with_false, &options).unwrap();
    let huber_shift = max_position_difference(&huber, &reference);
    std::println!(
        "false loop 15-45: Cauchy moves the solution by at most {robust_shift:.4} m \
         (ATE {:.3} m, {} solves), Huber by {huber_shift:.3} m (ATE {:.3} m), \
         plain least squares by {plain_shift:.2} m (ATE {:.2} m)",
        ate(&robust, &truth),
        report.iterations,
        ate(&huber, &truth),
        ate(&plain, &truth)
    );
    assert!(robust_shift < huber_shift && huber_shift < plain_shift);
    assert!(robust_shift < 0.02, "Cauchy: {robust_shift} m");
    assert!(plain_shift > 5.0, "plain: {plain_shift} m");
    assert!(ate(&robust, &truth) < 0.25);
}

#[test]
fn the_graduated_kernel_closes_a_large_drift_that_plain_cauchy_leaves_open() {
    // Four times the drift: 1.2 rad over the loop, 15 times the chain's own
    // standard deviation of √60 · 0.01 rad; the loop edges start thousands
    // of their own standard deviations off, where Cauchy at scale 3 has all
    // but let go of them.
    let (truth, nodes, edges) = synthetic_loop_with_drift(0.02);
    let before = ate(&nodes, &truth);
    let mut least_squares = nodes.clone();
    let options = PoseGraphOptions {
        loop_kernel: RobustKernel::None,
        ..PoseGraphOptions::default()
    };
    optimise(&mut least_squares, &edges, &options).unwrap();
    let mut graduated = nodes.clone();
    let report = optimise(&mut graduated, &edges, &PoseGraphOptions::default()).unwrap();
    assert!(report.converged(), "{report:?}");
    let mut direct = nodes.clone();
    let options = PoseGraphOptions {
        graduated_loop_kernel: false,
        ..PoseGraphOptions::default()
    };
    optimise(&mut direct, &edges, &options).unwrap();
    let (ls, gr, di) = (
        ate(&least_squares, &truth),
        ate(&graduated, &truth),
        ate(&direct, &truth),
    );
    std::println!(
        "0.02 rad/edge drift, ATE {before:.2} m: least squares {ls:.3} m, \
         graduated Cauchy {gr:.3} m ({} solves), Cauchy at scale 3 from the start {di:.2} m",
        report.iterations
    );
    assert!(before > 10.0);
    assert!(ls < 0.5 && gr < 0.5, "least squares {ls}, graduated {gr}");
    assert!(di > 5.0, "plain Cauchy {di}");
}

#[test]
fn a_500_node_route_of_two_and_a_half_laps_with_20_loops_solves_in_its_stated_scratch() {
    // 200 keyframes per lap of a 30 m circle, each lap a lane 1.5 m
    // further out; 20 loop edges join keyframes of the later laps to the
    // same place one lap earlier (span 200).
    let truth = circle(500, 200, 30.0);
    let mut rng = Rng::new(7);
    let (mut nodes, mut edges) = drifting_chain(&truth, 0.002, &mut rng);
    let loop_ends: Vec<usize> = (0..20).map(|i| 210 + 14 * i).collect();
    for &j in &loop_ends {
        edges.push(loop_edge(&truth, j - 200, j, &mut rng));
    }
    let need = scratch_len(&nodes, &edges).unwrap();
    // The stated memory: the chain's band (node 1 starts its own rows,
    // node 0 is fixed), each loop end's rows reaching 200 nodes back, and
    // 25 reals per node.
    let envelope: usize = (0..500)
        .map(|k| match k {
            0 | 1 => 21,
            _ if loop_ends.contains(&k) => 36 * 200 + 21,
            _ => 36 + 21,
        })
        .sum();
    assert_eq!(need.reals, envelope + 25 * 500);
    assert_eq!(need.indices, 1500);
    let dense = max_scratch_len(500).reals;
    std::println!(
        "500 nodes, 519 edges (20 loops of span 200): scratch {} reals ({:.2} MB) + {} indices, \
         a dense triangle would be {} reals ({:.1} MB)",
        need.reals,
        need.reals as f64 * 8e-6,
        need.indices,
        dense,
        dense as f64 * 8e-6
    );
    assert!(need.reals * 10 < dense);
    std::println!(
        "caller storage: {} bytes per node, {} bytes per edge",
        core::mem::size_of::<PoseGraphNode>(),
        core::mem::size_of::<PoseGraphEdge>()
    );
    let before = ate(&nodes, &truth);
    let report = optimise(&mut nodes, &edges, &PoseGraphOptions::default()).unwrap();
    let after = ate(&nodes, &truth);
    std::println!(
        "500 nodes: ATE {before:.3} m -> {after:.3} m, {} solves, {:?}",
        report.iterations,
        report.termination
    );
    assert!(report.converged(), "{report:?}");
    assert!(after < 0.1 * before, "ATE {before} -> {after}");
}

#[test]
fn exact_measurements_leave_the_ground_truth_where_it_is() {
    let truth = circle(40, 40, 10.0);
    let info = isotropic_information(SIGMA_T, SIGMA_R);
    let mut edges: Vec<PoseGraphEdge> = (0..39)
        .map(|k| PoseGraphEdge {
            kind: EdgeKind::Odometry,
            a: k,
            b: k + 1,
            T_a_b: truth[k].inverse() * truth[k + 1],
            information: info,
        })
        .collect();
    for (a, b) in [(39, 0), (5, 30), (20, 2)] {
        edges.push(PoseGraphEdge {
            kind: EdgeKind::Loop,
            a,
            b,
            T_a_b: truth[a].inverse() * truth[b],
            information: info,
        });
    }
    let mut nodes: Vec<PoseGraphNode> = truth
        .iter()
        .enumerate()
        .map(|(k, t)| PoseGraphNode {
            T_world_kf: *t,
            fixed: k == 0,
        })
        .collect();
    for e in &edges {
        let r = edge_residual(&nodes[e.a].T_world_kf, &nodes[e.b].T_world_kf, &e.T_a_b);
        assert!(r.norm() < 1e-12);
    }
    let report = optimise(&mut nodes, &edges, &PoseGraphOptions::default()).unwrap();
    assert!(report.converged());
    assert!(report.final_cost < 1e-18, "{report:?}");
    for (n, t) in nodes.iter().zip(&truth) {
        assert!((n.T_world_kf.matrix() - t.matrix()).abs().max() < 1e-9);
    }
}

#[test]
fn fixed_nodes_stay_exactly_where_they_were() {
    let (truth, mut nodes, edges) = synthetic_loop();
    // Fix node 30 too, at its (drifted) odometry pose.
    nodes[30].fixed = true;
    let n0 = nodes[0];
    let n30 = nodes[30];
    let before = (nodes[59].T_world_kf.translation - truth[59].translation).norm();
    let report = optimise(&mut nodes, &edges, &PoseGraphOptions::default()).unwrap();
    assert_eq!(report.free_nodes, 58);
    assert!(report.accepted_steps > 0);
    assert_eq!(nodes[0], n0);
    assert_eq!(nodes[30], n30);
    // The others moved: the closure end came back towards the start.
    let after = (nodes[59].T_world_kf.translation - truth[59].translation).norm();
    assert!(
        after < 0.5 * before,
        "node 59 off by {before} m, then {after} m"
    );
}

#[test]
fn all_nodes_fixed_solves_nothing_and_reports_the_cost() {
    let (_, mut nodes, edges) = synthetic_loop();
    for n in nodes.iter_mut() {
        n.fixed = true;
    }
    let before = nodes.clone();
    let report = optimise(&mut nodes, &edges, &PoseGraphOptions::default()).unwrap();
    assert_eq!(report.termination, Termination::NothingToOptimise);
    assert_eq!(report.iterations, 0);
    let cost = pose_graph_cost(&nodes, &edges, &PoseGraphOptions::default());
    assert!(cost > 1.0);
    assert_eq!(report.final_cost, cost);
    assert_eq!(nodes, before);
}

#[test]
fn the_same_input_gives_bit_identical_output() {
    let (_, nodes, edges) = synthetic_loop();
    let mut a = nodes.clone();
    let mut b = nodes.clone();
    let ra = optimise(&mut a, &edges, &PoseGraphOptions::default()).unwrap();
    // Dirty scratch of another size must not change anything.
    let need = scratch_len(&b, &edges).unwrap();
    let mut reals = vec![1e300; need.reals + 17];
    let mut indices = vec![7; need.indices + 3];
    let rb = optimise_pose_graph(
        &mut b,
        &edges,
        &PoseGraphOptions::default(),
        &mut reals,
        &mut indices,
    )
    .unwrap();
    assert_eq!(a, b);
    assert_eq!(ra, rb);
}

#[test]
fn short_scratch_is_a_typed_error_and_exact_scratch_is_enough() {
    let (_, nodes, edges) = synthetic_loop();
    let need = scratch_len(&nodes, &edges).unwrap();
    // Envelope of this graph: the chain (node 1's rows start at itself, the
    // others' at their predecessor) and the loop rows of 57 (to 2) and
    // 58 (to 1); node 0 is fixed.
    let mut envelope = 0;
    for k in 0..60 {
        let first = match k {
            0 | 1 => k,
            57 => 2,
            58 => 1,
            _ => k - 1,
        };
        envelope += 36 * (k - first) + 21;
    }
    assert_eq!(need.reals, envelope + 25 * 60);
    assert_eq!(need.indices, 3 * 60);
    let options = PoseGraphOptions::default();
    let mut n = nodes.clone();
    let mut reals = vec![0.0; need.reals];
    let mut indices = vec![0; need.indices];
    assert_eq!(
        optimise_pose_graph(
            &mut n,
            &edges,
            &options,
            &mut reals[..need.reals - 1],
            &mut indices
        ),
        Err(PoseGraphError::RealScratchTooShort {
            needed: need.reals,
            got: need.reals - 1
        })
    );
    assert_eq!(
        optimise_pose_graph(
            &mut n,
            &edges,
            &options,
            &mut reals,
            &mut indices[..need.indices - 1]
        ),
        Err(PoseGraphError::IndexScratchTooShort {
            needed: need.indices,
            got: need.indices - 1
        })
    );
    assert_eq!(n, nodes);
    assert!(optimise_pose_graph(&mut n, &edges, &options, &mut reals, &mut indices).is_ok());
    let bound = max_scratch_len(60);
    assert!(need.reals < bound.reals && need.indices == bound.indices);
    // The bound is the full triangle: every node's rows back to node 0.
    assert_eq!(
        bound.reals,
        (0..60).map(|k| 36 * k + 21).sum::<usize>() + 25 * 60
    );
}

#[test]
fn bad_input_is_refused_with_its_index_and_nothing_moves() {
    let (_, nodes, edges) = synthetic_loop();
    let options = PoseGraphOptions::default();
    let check = |nodes_in: &[PoseGraphNode], edges_in: &[PoseGraphEdge], want| {
        let mut n = nodes_in.to_vec();
        let mut reals = vec![0.0; max_scratch_len(n.len()).reals];
        let mut indices = vec![0; max_scratch_len(n.len()).indices];
        let got = optimise_pose_graph(&mut n, edges_in, &options, &mut reals, &mut indices);
        assert_eq!(got, Err(want));
        assert_eq!(n, nodes_in);
    };
    let mut e = edges.clone();
    e[5].b = 60;
    check(&nodes, &e, PoseGraphError::NodeIndex { edge: 5 });
    assert_eq!(
        scratch_len(&nodes, &e),
        Err(PoseGraphError::NodeIndex { edge: 5 })
    );
    let mut e = edges.clone();
    e[7].b = e[7].a;
    check(&nodes, &e, PoseGraphError::SelfEdge { edge: 7 });
    let mut e = edges.clone();
    e[3].T_a_b.translation.z = f64::NAN;
    check(&nodes, &e, PoseGraphError::NonFiniteMeasurement { edge: 3 });
    let mut e = edges.clone();
    e[4].information[(0, 1)] = 10.0;
    check(&nodes, &e, PoseGraphError::BadInformation { edge: 4 });
    let mut e = edges.clone();
    e[6].information[(5, 5)] = -1.0;
    check(&nodes, &e, PoseGraphError::BadInformation { edge: 6 });
    let mut e = edges.clone();
    e[8].information[(2, 2)] = f64::INFINITY;
    check(&nodes, &e, PoseGraphError::BadInformation { edge: 8 });
    let mut n = nodes.clone();
    n[9].T_world_kf.translation.x = f64::INFINITY;
    check(&n, &edges, PoseGraphError::NonFiniteNode { node: 9 });
    let mut n = nodes.clone();
    n[0].fixed = false;
    check(&n, &edges, PoseGraphError::NoFixedNode);
    // Cut the chain between 20 and 21 and drop the loops: 21.. float.
    let e: Vec<PoseGraphEdge> = edges
        .iter()
        .copied()
        .filter(|e| e.kind == EdgeKind::Odometry && e.a != 20)
        .collect();
    check(&nodes, &e, PoseGraphError::Disconnected { node: 21 });
    // With the loops the cut chain is connected again, through them.
    let e: Vec<PoseGraphEdge> = edges.iter().copied().filter(|e| e.a != 20).collect();
    let mut n = nodes.clone();
    assert!(optimise(&mut n, &e, &options).is_ok());
    let bad_options = [
        PoseGraphOptions {
            loop_kernel: RobustKernel::Cauchy { scale: 0.0 },
            ..options
        },
        PoseGraphOptions {
            odometry_kernel: RobustKernel::Huber { scale: f64::NAN },
            ..options
        },
        PoseGraphOptions {
            initial_lambda: 0.0,
            ..options
        },
        PoseGraphOptions {
            gradient_tolerance: -1.0,
            ..options
        },
    ];
    for bad in bad_options {
        check_options(&nodes, &edges, &bad);
    }
}

/// `bad` options are refused and nothing moves.
fn check_options(nodes: &[PoseGraphNode], edges: &[PoseGraphEdge], bad: &PoseGraphOptions) {
    let mut n = nodes.to_vec();
    let mut reals = vec![0.0; max_scratch_len(n.len()).reals];
    let mut indices = vec![0; max_scratch_len(n.len()).indices];
    assert_eq!(
        optimise_pose_graph(&mut n, edges, bad, &mut reals, &mut indices),
        Err(PoseGraphError::BadOptions)
    );
    assert_eq!(n, nodes);
}

#[test]
fn with_information_blind_to_the_drift_the_robust_optimum_leaves_the_loop_open() {
    // 0.01 rad/edge of drift, but every edge claims only the noise
    // (0.002 rad): closing would cost each odometry edge 5σ, so under the
    // kernel the loops are the outliers. Least squares closes anyway.
    let (truth, nodes, mut edges) = synthetic_loop_with_drift(0.01);
    for e in edges.iter_mut() {
        e.information = isotropic_information(NOISE_T, NOISE_R);
    }
    let before = ate(&nodes, &truth);
    let mut robust = nodes.clone();
    optimise(&mut robust, &edges, &PoseGraphOptions::default()).unwrap();
    let mut least_squares = nodes.clone();
    let options = PoseGraphOptions {
        loop_kernel: RobustKernel::None,
        ..PoseGraphOptions::default()
    };
    optimise(&mut least_squares, &edges, &options).unwrap();
    let (r, l) = (ate(&robust, &truth), ate(&least_squares, &truth));
    std::println!(
        "information blind to the drift: ATE {before:.2} m -> graduated Cauchy {r:.2} m, \
         least squares {l:.3} m"
    );
    assert!(r > 0.8 * before, "robust {r} m");
    assert!(l < 0.5, "least squares {l} m");
}
