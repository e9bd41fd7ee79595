//! Geometry tests of TSDF fusion against simulator worlds of a few analytic
//! shapes (`sim::scenes::analytic`) and the `urban` scene: ground-truth depth
//! from the simulator's ray casting, errors from its exact surface distances.

use super::fusion::{HostTsdf, Strategy};
use super::incremental::IncrementalMesher;
use super::ply::{ply_bytes, Mesh};
use crate::sim::ground_truth::{distance_along, omnidepth};
use crate::sim::scenes::analytic::shapes_world;
use crate::sim::shape::Shape;
use crate::sim::World;
use glam::Vec3;
use omnislam_core::math::{Se3, Vector3};
use omnislam_core::sweep::EquirectGrid;
use omnislam_core::tsdf::{DepthEncoding, IntegratorConfig, MeshConfig};

pub(super) fn grid() -> EquirectGrid {
    EquirectGrid::default()
}

pub(super) fn at(x: f64, y: f64, z: f64, yaw: f64) -> Se3 {
    Se3::from_axis_angle_translation(&Vector3::new(0.0, yaw, 0.0), &Vector3::new(x, y, z))
}

/// A floor 1.6 m below the rig (large enough that its edges are out of
/// range) and a sphere of radius 1 m, 0.6 m above the floor: more than
/// twice the truncation distance (3v at v ≤ 0.1 m), so the two surfaces'
/// truncation bands do not overlap — closer than δ, a TSDF cannot hold both
/// (the voxels between get the floor's and the sphere's distances at once).
pub(super) fn plane_and_sphere() -> World {
    shapes_world(
        &[
            floor(1.6),
            Shape::Sphere {
                center: Vec3::new(0.0, 0.0, 3.0),
                radius: 1.0,
            },
        ],
        4.0,
        1,
    )
}

/// A floor `y` metres below the rig, 100 m × 100 m around it.
pub(super) fn floor(y: f32) -> Shape {
    Shape::rect(Vec3::new(-50.0, y, -50.0), Vec3::new(50.0, y, 50.0))
}

/// The distance from `q` to the nearest surface of `world`, metres.
fn distance(world: &World, q: &Vector3<f64>) -> f64 {
    world.surface_distance([q.x, q.y, q.z])
}

pub(super) fn poses() -> Vec<Se3> {
    vec![
        at(0.0, 0.0, 0.0, 0.0),
        at(1.0, -0.2, 0.5, 0.3),
        at(-1.2, 0.1, 0.8, -0.5),
        at(2.5, 0.0, 3.2, 1.2),
        at(-2.4, -0.3, 3.5, 2.0),
        at(0.3, 0.0, 6.0, 3.0),
        // From above: no pose at rig height sees the top of the sphere (its
        // normal there points up, −y, and those rigs are all below it); far
        // enough that the upper half stays within the ±45° latitude band.
        at(-3.0, -2.2, 2.6, 0.7),
        at(2.8, -2.2, 3.6, -2.0),
    ]
}

fn fuse(world: &World, poses: &[Se3], cfg: IntegratorConfig, strategy: Strategy) -> HostTsdf {
    let g = grid();
    let mut map = HostTsdf::new(g, cfg, strategy, 20_000).unwrap();
    for p in poses {
        let depth = omnidepth(world, &g, p);
        let st = map
            .integrate(&depth, DepthEncoding::InverseDepth, None, p)
            .unwrap();
        assert_eq!(st.voxels_dropped, 0);
    }
    map
}

fn errors(world: &World, mesh: &Mesh) -> Vec<f64> {
    let mut e: Vec<f64> = mesh
        .vertices
        .iter()
        .map(|v| distance(world, &Vector3::new(v[0] as f64, v[1] as f64, v[2] as f64)))
        .collect();
    e.sort_by(f64::total_cmp);
    e
}

/// `true` when some pose sees the surface point nearest to `q` directly
/// (unoccluded, within the ±45° latitude band) at an incidence whose cosine
/// is at least the integrator's normal limit: the parts of the surface a
/// projective TSDF can place exactly. The rest (seen only at grazing
/// incidence, or not at all, like the cap under the sphere that no rig is
/// low enough to see) is extrapolated from the truncation band.
fn well_observed(world: &World, poses: &[Se3], q: &Vector3<f64>) -> bool {
    let g = grid();
    let Some((object, _, _)) = world.surface_at([q.x, q.y, q.z]) else {
        return false;
    };
    let (p, n) = match world.objects[object as usize].shape {
        Shape::Sphere { center, radius } => {
            let centre = Vector3::new(center.x, center.y, center.z).cast::<f64>();
            let n = (q - centre).normalize();
            (centre + n * f64::from(radius), n)
        }
        Shape::Rect { axis, value, .. } => {
            let mut p = *q;
            p[axis] = f64::from(value);
            (p, Vector3::ith(axis, 1.0))
        }
        _ => return false,
    };
    poses.iter().any(|pose| {
        let o = pose.translation;
        let to = p - o;
        let dist = to.norm();
        let d = to / dist;
        let lat = pose.inverse().transform_vector(&d).y.asin();
        let cos = n.dot(&d).abs();
        lat.abs() <= g.max_latitude
            && cos >= omnislam_core::tsdf::MIN_INCIDENCE_COS as f64
            && distance_along(world, [o.x, o.y, o.z], [d.x, d.y, d.z])
                .is_some_and(|t| t > dist - 0.02)
    })
}

fn check_within_half_voxel(strategy: Strategy) {
    let scene = plane_and_sphere();
    let v = 0.1f32;
    let mut cfg = IntegratorConfig::new(v);
    cfg.max_ray_length = 8.0;
    let mut map = fuse(&scene, &poses(), cfg, strategy);
    let mesh = map.mesh(&MeshConfig::default()).unwrap();
    assert!(
        mesh.triangles.len() > 1000,
        "{} triangles",
        mesh.triangles.len()
    );
    let e = errors(&scene, &mesh);
    let max = *e.last().unwrap();
    let p99 = e[e.len() * 99 / 100];
    let mean = e.iter().sum::<f64>() / e.len() as f64;
    eprintln!(
        "{strategy:?}: {} vertices, mean {mean:.4} m, p99 {p99:.4} m, max {max:.4} m (v = {v})",
        e.len()
    );
    // Where the surface was seen at a usable incidence the mesh is within
    // v/2 of it; elsewhere (grazing-only views, hidden cap) within v.
    let poses = poses();
    let (mut seen, mut worst_seen, mut worst_other) = (0usize, 0.0f64, 0.0f64);
    for p in &mesh.vertices {
        let q = Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64);
        let e = distance(&scene, &q);
        if well_observed(&scene, &poses, &q) {
            seen += 1;
            worst_seen = worst_seen.max(e);
        } else {
            worst_other = worst_other.max(e);
        }
    }
    eprintln!(
        "{strategy:?}: {seen} well-observed vertices, max {worst_seen:.4} m; others max {worst_other:.4} m"
    );
    assert!(seen * 10 > mesh.vertices.len() * 9, "{seen} well observed");
    assert!(
        worst_seen <= v as f64 / 2.0,
        "max error {worst_seen} m > v/2 where observed"
    );
    assert!(worst_other <= v as f64, "max error {worst_other} m > v");
    assert!(max <= v as f64);
    // The sphere is covered all round: vertices near every side of it.
    for dir in [
        [1.0, 0.0, 0.0],
        [-1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.0, 0.0, -1.0],
        [0.0, -1.0, 0.0],
    ] {
        let target = Vector3::new(dir[0], dir[1], 3.0 + dir[2]);
        let near = mesh
            .vertices
            .iter()
            .any(|p| (Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64) - target).norm() < 0.15);
        assert!(near, "no mesh near {target:?}");
    }
    // Normals point away from the sphere centre on the sphere.
    let mut outward = 0;
    let mut total = 0;
    for (p, n) in mesh.vertices.iter().zip(&mesh.normals) {
        let r = Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64 - 3.0);
        if (r.norm() - 1.0).abs() < 0.06 {
            total += 1;
            if r.dot(&Vector3::new(n[0] as f64, n[1] as f64, n[2] as f64)) > 0.0 {
                outward += 1;
            }
        }
    }
    assert!(
        total > 100 && outward * 100 >= total * 98,
        "{outward}/{total}"
    );
}

#[test]
fn plane_and_sphere_mesh_within_half_voxel_simple() {
    check_within_half_voxel(Strategy::Simple);
}

#[test]
fn plane_and_sphere_mesh_within_half_voxel_merged() {
    check_within_half_voxel(Strategy::Merged);
}

#[test]
fn plane_and_sphere_mesh_within_half_voxel_hybrid() {
    check_within_half_voxel(Strategy::Hybrid);
}

#[test]
fn plane_and_sphere_mesh_within_half_voxel_projective() {
    check_within_half_voxel(Strategy::Projective);
}

#[test]
fn mesh_is_watertight_on_the_sphere() {
    check_watertight_on_the_sphere(Strategy::Merged);
}

#[test]
fn mesh_is_watertight_on_the_sphere_simple() {
    check_watertight_on_the_sphere(Strategy::Simple);
}

#[test]
fn mesh_is_watertight_on_the_sphere_hybrid() {
    check_watertight_on_the_sphere(Strategy::Hybrid);
}

#[test]
fn mesh_is_watertight_on_the_sphere_projective() {
    check_watertight_on_the_sphere(Strategy::Projective);
}

fn check_watertight_on_the_sphere(strategy: Strategy) {
    // Every edge of the observed part of the sphere is shared by exactly two
    // triangles of the whole mesh (welded vertices, no cracks between cells
    // or blocks). The cap under the sphere (y > 0.6) is excluded: no pose
    // is low enough to see it, so the mesh legitimately ends there.
    let scene = plane_and_sphere();
    let mut cfg = IntegratorConfig::new(0.1);
    cfg.max_ray_length = 8.0;
    let mut map = fuse(&scene, &poses(), cfg, strategy);
    let mesh = map.mesh(&MeshConfig::default()).unwrap();
    let on_sphere = |i: u32| {
        let p = mesh.vertices[i as usize];
        let r = Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64 - 3.0).norm();
        (r - 1.0).abs() < 0.1 && p[1] < 0.6
    };
    let mut uses = std::collections::HashMap::new();
    for t in &mesh.triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            *uses.entry((a.min(b), a.max(b))).or_insert(0u32) += 1;
        }
    }
    let mut sphere_edges = 0;
    let mut bad = Vec::new();
    for t in &mesh.triangles {
        if t.iter().all(|&i| on_sphere(i)) {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                sphere_edges += 1;
                let n = uses[&(a.min(b), a.max(b))];
                if n != 2 {
                    bad.push((mesh.vertices[a as usize], n));
                }
            }
        }
    }
    assert!(sphere_edges > 3000, "{sphere_edges} sphere edges");
    assert!(
        bad.is_empty(),
        "{} of {sphere_edges} sphere edges not shared twice, e.g. {:?}",
        bad.len(),
        &bad[..bad.len().min(5)]
    );
}

#[test]
fn carving_removes_an_object_that_left() {
    check_carving_removes_an_object_that_left(Strategy::Merged);
}

#[test]
fn carving_removes_an_object_that_left_simple() {
    check_carving_removes_an_object_that_left(Strategy::Simple);
}

#[test]
fn carving_removes_an_object_that_left_hybrid() {
    check_carving_removes_an_object_that_left(Strategy::Hybrid);
}

#[test]
fn carving_removes_an_object_that_left_projective() {
    check_carving_removes_an_object_that_left(Strategy::Projective);
}

fn check_carving_removes_an_object_that_left(strategy: Strategy) {
    let v = 0.1f32;
    let wall = Shape::rect(Vec3::new(-6.0, -3.0, 6.0), Vec3::new(6.0, 3.0, 6.0));
    let object = Shape::Box {
        min: Vec3::new(-0.5, -0.5, 2.5),
        max: Vec3::new(0.5, 0.5, 3.5),
    };
    let with = shapes_world(&[floor(1.2), wall, object], 4.0, 1);
    let without = shapes_world(&[floor(1.2), wall], 4.0, 1);
    let mut cfg = IntegratorConfig::new(v);
    cfg.max_ray_length = 10.0;
    let g = grid();
    let mut map = HostTsdf::new(g, cfg, strategy, 20_000).unwrap();
    let ps = [
        at(0.0, 0.0, 0.0, 0.0),
        at(0.4, 0.0, 0.2, 0.1),
        at(-0.4, 0.0, 0.2, -0.1),
    ];
    let near_object = |m: &Mesh| {
        m.vertices
            .iter()
            .filter(|p| {
                let q = [p[0] as f64, p[1] as f64, p[2] as f64];
                object.sdf(q).abs() < 0.1 && without.surface_distance(q) > 0.3
            })
            .count()
    };
    for p in &ps {
        let d = omnidepth(&with, &g, p);
        map.integrate(&d, DepthEncoding::InverseDepth, None, p)
            .unwrap();
    }
    let before = near_object(&map.mesh(&MeshConfig::default()).unwrap());
    eprintln!("{strategy:?}: {before} vertices of the object");
    assert!(before > 200, "object not mapped first ({before} vertices)");
    for i in 0..6 {
        let p = at(0.2 * (i as f64 - 2.5), 0.0, 0.1 * i as f64, 0.05 * i as f64);
        let d = omnidepth(&without, &g, &p);
        map.integrate(&d, DepthEncoding::InverseDepth, None, &p)
            .unwrap();
    }
    let mesh = map.mesh(&MeshConfig::default()).unwrap();
    let after = near_object(&mesh);
    assert_eq!(
        after, 0,
        "{after} vertices of the removed object remain (was {before})"
    );
    // The wall behind it is there.
    let wall_hits = mesh
        .vertices
        .iter()
        .filter(|p| wall.sdf([p[0] as f64, p[1] as f64, p[2] as f64]).abs() < 0.05)
        .count();
    assert!(wall_hits > 500);
    // And a voxel at the object's centre is now free space.
    let vox = map.voxel_at([0.0, 0.0, 2.6]).unwrap();
    assert!(vox.distance > 0.0 && vox.weight > 0.0);
}

#[test]
fn same_input_gives_identical_ply() {
    let scene = plane_and_sphere();
    let mut cfg = IntegratorConfig::new(0.15);
    cfg.max_ray_length = 8.0;
    let a = ply_bytes(
        &fuse(&scene, &poses()[..3], cfg, Strategy::Merged)
            .mesh(&MeshConfig::default())
            .unwrap(),
    );
    let b = ply_bytes(
        &fuse(&scene, &poses()[..3], cfg, Strategy::Merged)
            .mesh(&MeshConfig::default())
            .unwrap(),
    );
    assert!(a.len() > 10_000);
    assert!(a == b);
    let hybrid = || {
        ply_bytes(
            &fuse(&scene, &poses()[..3], cfg, Strategy::Hybrid)
                .mesh(&MeshConfig::default())
                .unwrap(),
        )
    };
    let (g, h) = (hybrid(), hybrid());
    assert!(g.len() > 10_000);
    assert!(g == h);
}

#[test]
fn index_encoding_and_confidence() {
    // The same scene as an inverse-depth index map gives the same mesh
    // (up to quantisation), and zero confidence removes everything.
    use omnislam_core::sweep::InverseDepthHypotheses;
    let scene = plane_and_sphere();
    let g = grid();
    let pose = Se3::identity();
    let inv = omnidepth(&scene, &g, &pose);
    let h = InverseDepthHypotheses::from_min_depth(192, 0.5);
    let idx: Vec<f32> = inv.iter().map(|&x| h.index(x as f64) as f32).collect();
    let mut cfg = IntegratorConfig::new(0.1);
    cfg.max_ray_length = 8.0;
    let mut a = HostTsdf::new(g, cfg, Strategy::Merged, 20_000).unwrap();
    a.integrate(&idx, DepthEncoding::InverseDepthIndex(h), None, &pose)
        .unwrap();
    let mesh = a
        .mesh(&MeshConfig {
            min_weight: 1e-4,
            observation_threshold: 0,
        })
        .unwrap();
    let e = errors(&scene, &mesh);
    assert!(e[e.len() / 2] < 0.05);
    cfg.min_confidence = 0.5;
    let mut b = HostTsdf::new(g, cfg, Strategy::Merged, 20_000).unwrap();
    let conf = vec![0.0f32; g.len()];
    let st = b
        .integrate(
            &idx,
            DepthEncoding::InverseDepthIndex(h),
            Some(&conf),
            &pose,
        )
        .unwrap();
    assert_eq!(st.skipped_confidence as usize, g.len());
    assert_eq!(b.block_count(), 0);
}

#[test]
fn urban_with_ground_truth_is_complete_and_accurate() {
    check_urban_with_ground_truth(Strategy::Merged);
}

#[test]
fn urban_with_ground_truth_is_complete_and_accurate_simple() {
    check_urban_with_ground_truth(Strategy::Simple);
}

#[test]
fn urban_with_ground_truth_is_complete_and_accurate_hybrid() {
    check_urban_with_ground_truth(Strategy::Hybrid);
}

#[test]
fn urban_with_ground_truth_is_complete_and_accurate_projective() {
    check_urban_with_ground_truth(Strategy::Projective);
}

fn check_urban_with_ground_truth(strategy: Strategy) {
    // The simulator's `urban` street with GT depth and GT poses at
    // v = 0.15 m (the paper's map evaluation at 0.3 m): completeness against
    // the surface points the GT rays hit within 20 m (well inside the 30 m
    // range, so every sample had the chance to be fused), accuracy against
    // the analytic surface (exact signed distances of the world's shapes).
    use crate::map::evaluate_map;
    use crate::sim::sequence::{sequence_poses, SequenceSpec};
    use crate::sim::{build_scene, SceneKind, SceneParams};
    let params = SceneParams::new(SceneKind::Urban, 7);
    let scene = build_scene(&params);
    let spec = SequenceSpec::new(params, 6);
    let g = spec.gt_grid();
    let cfg = IntegratorConfig::new(0.15);
    let mut map = HostTsdf::new(g, cfg, strategy, 60_000).unwrap();
    let mut samples: Vec<[f32; 3]> = Vec::new();
    for (_, pose) in sequence_poses(&scene, &spec) {
        let inv = omnidepth(&scene.world, &g, &pose);
        let st = map
            .integrate(&inv, DepthEncoding::InverseDepth, None, &pose)
            .unwrap();
        assert_eq!(st.voxels_dropped, 0);
        for y in (0..g.height).step_by(2) {
            for x in (0..g.width).step_by(2) {
                let v = inv[y * g.width + x] as f64;
                if v > 1.0 / 20.0 {
                    let p = pose.transform_point(&(g.ray(x as f64, y as f64) / v));
                    samples.push([p.x as f32, p.y as f32, p.z as f32]);
                }
            }
        }
    }
    let mesh = map.mesh(&MeshConfig::default()).unwrap();
    assert!(mesh.vertices.len() > 10_000, "{}", mesh.vertices.len());
    let thresholds = [0.05, 0.1, 0.2, 0.3];
    let e = evaluate_map(&mesh.vertices, &samples, &thresholds);
    let distances: Vec<f64> = mesh
        .vertices
        .iter()
        .map(|p| {
            scene
                .world
                .surface_distance([p[0] as f64, p[1] as f64, p[2] as f64])
        })
        .collect();
    let accuracy_at =
        |t: f64| distances.iter().filter(|&&d| d <= t).count() as f64 / distances.len() as f64;
    for (k, &t) in thresholds.iter().enumerate() {
        eprintln!(
            "urban {strategy:?}: {} vertices, {} samples; completeness@{t} {:.4}, accuracy@{t} {:.4} (vs samples {:.4})",
            mesh.vertices.len(),
            samples.len(),
            e.scores[k].completeness,
            accuracy_at(t),
            e.scores[k].accuracy
        );
    }
    let accurate = accuracy_at(0.3);
    assert!(e.scores[3].completeness >= 0.95, "{e:?}");
    assert!(accurate >= 0.95, "accuracy {accurate}");
}

#[test]
fn hybrid_split_leaves_no_crack_in_the_floor() {
    // The hybrid strategy projects the voxels of the mixed cubes nearer than
    // `v/(2α)` (5.1 m at v = 0.1 m on the default grid) and leaves the rest
    // to the rays: the floor 1.6 m below the rig crosses that distance on a
    // ring 4.8 m out. There the mesh must be closed (every edge shared by
    // two triangles), on the floor, and as complete as the simple
    // strategy's, which casts rays everywhere.
    let scene = shapes_world(&[floor(1.6)], 4.0, 1);
    let v = 0.1f32;
    let mut cfg = IntegratorConfig::new(v);
    cfg.max_ray_length = 8.0;
    let poses = [
        at(0.0, 0.0, 0.0, 0.0),
        at(0.05, 0.0, 0.03, 0.1),
        at(-0.04, 0.0, 0.06, -0.2),
        at(0.02, 0.0, -0.05, 0.3),
        at(0.0, 0.0, 0.08, 0.5),
    ];
    let on_ring = |p: [f32; 3]| (4.3..5.3).contains(&(p[0] as f64).hypot(p[2] as f64));
    let ring_of = |strategy: Strategy| {
        let mut map = fuse(&scene, &poses, cfg, strategy);
        let mesh = map.mesh(&MeshConfig::default()).unwrap();
        let ring: Vec<usize> = (0..mesh.vertices.len())
            .filter(|&i| on_ring(mesh.vertices[i]))
            .collect();
        (mesh, ring)
    };
    let (mesh, ring) = ring_of(Strategy::Hybrid);
    let (_, ring_simple) = ring_of(Strategy::Simple);
    assert!(ring.len() > 1000, "{} ring vertices", ring.len());
    assert!(
        ring.len() as f64 >= 0.97 * ring_simple.len() as f64,
        "hybrid {} ring vertices, simple {}",
        ring.len(),
        ring_simple.len()
    );
    for &i in &ring {
        let p = mesh.vertices[i];
        let e = (p[1] as f64 - 1.6).abs();
        assert!(e <= v as f64 / 2.0, "vertex {p:?} {e} m off the floor");
    }
    let mut uses = std::collections::HashMap::new();
    for t in &mesh.triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            *uses.entry((a.min(b), a.max(b))).or_insert(0u32) += 1;
        }
    }
    let ring_triangles = mesh
        .triangles
        .iter()
        .filter(|t| t.iter().all(|&i| on_ring(mesh.vertices[i as usize])));
    for t in ring_triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            let n = uses[&(a.min(b), a.max(b))];
            assert_eq!(
                n, 2,
                "edge at {:?} used {n} times",
                mesh.vertices[a as usize]
            );
        }
    }
}

/// The incremental mesher after each frame gives the full re-mesh's mesh
/// bit for bit, re-meshes nothing when nothing changed, and after one
/// more frame re-meshes only the blocks that frame changed and those
/// reading them.
#[test]
fn incremental_mesh_equals_a_full_re_mesh() {
    let scene = plane_and_sphere();
    let g = grid();
    let mut cfg = IntegratorConfig::new(0.1);
    cfg.max_ray_length = 8.0;
    let mut map = HostTsdf::new(g, cfg, Strategy::Hybrid, 40_000).unwrap();
    let mut mesher = IncrementalMesher::new(MeshConfig::default());
    for p in &poses()[..4] {
        let depth = omnidepth(&scene, &g, p);
        map.integrate(&depth, DepthEncoding::InverseDepth, None, p)
            .unwrap();
        let inc = mesher.update(&mut map).unwrap();
        let full = map.mesh(&MeshConfig::default()).unwrap();
        assert!(full.triangles.len() > 1000);
        assert!(inc == full, "incremental mesh differs from the full one");
        let st = mesher.stats();
        assert!(st.blocks_remeshed <= 8 * st.blocks_changed);
    }
    mesher.update(&mut map).unwrap();
    assert_eq!(mesher.stats().blocks_remeshed, 0);
    // One more frame from a rig near the sphere, with a short range:
    // only the blocks within its reach change and are re-meshed.
    let p = at(0.0, 0.0, 1.5, 0.0);
    let mut short = HostTsdf::new(g, cfg, Strategy::Hybrid, 40_000).unwrap();
    let depth = omnidepth(&scene, &g, &p);
    short
        .integrate(&depth, DepthEncoding::InverseDepth, None, &p)
        .unwrap();
    map.integrate(&depth, DepthEncoding::InverseDepth, None, &p)
        .unwrap();
    let inc = mesher.update(&mut map).unwrap();
    assert!(inc == map.mesh(&MeshConfig::default()).unwrap());
    let st = mesher.stats();
    // The frame changed the blocks it reached (as many as it allocates in
    // an empty map) and no others.
    assert_eq!(st.blocks_changed, short.block_count(), "{st:?}");
    assert!(st.blocks_changed < st.blocks_total, "{st:?}");
}
