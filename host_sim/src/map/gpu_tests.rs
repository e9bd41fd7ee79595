//! Parity of the Vulkan TSDF integration ([`VulkanTsdf`]) with its CPU
//! twin (the projective strategy) on lavapipe, or whatever device
//! `OMNISLAM_VULKAN_DEVICE` selects: the same frames into both, then the
//! same blocks allocated, equal observation counts, stamps, change epochs
//! and surface flags, distances and weights within float rounding, equal
//! counters. Without a Vulkan driver the tests say loudly that they were
//! skipped ([`skip`]; a failure under `CI=true`).

use super::fusion::{HostTsdf, Strategy};
use super::gpu::VulkanTsdf;
use super::tests::{at, floor, grid, plane_and_sphere, poses};
use crate::samples::skip;
use crate::sim::ground_truth::omnidepth;
use crate::sim::scenes::analytic::shapes_world;
use crate::sim::shape::Shape;
use crate::sim::World;
use glam::Vec3;
use omnislam_core::math::Se3;
use omnislam_core::sweep::EquirectGrid;
use omnislam_core::tsdf::{DepthEncoding, IntegrationStats, IntegratorConfig, MeshConfig};
use omnislam_vulkan::{Context, GpuTsdfError, VkError};

/// A Vulkan context, or `None` after a loud skip.
fn vulkan() -> Option<Context> {
    match Context::new(None) {
        Ok(c) => Some(c),
        Err(e) => {
            skip(&format!("no Vulkan device ({e})"));
            None
        }
    }
}

/// How far apart two maps are.
#[derive(Debug, Default)]
struct Parity {
    blocks: usize,
    observed: usize,
    /// Voxels whose distance and weight are the same bits.
    exact: usize,
    max_distance: f32,
    max_weight_rel: f32,
}

/// Compares the twin's map with the GPU's: panics on any difference in
/// the blocks allocated, observations, stamps, epochs or surface flags;
/// returns the largest differences of the values.
fn compare(twin: &mut HostTsdf, gpu: &mut HostTsdf) -> Parity {
    twin.with_store(|a| {
        gpu.with_store(|b| {
            assert_eq!(a.len(), b.len(), "blocks allocated");
            let mut p = Parity {
                blocks: a.len(),
                ..Parity::default()
            };
            for ba in a.blocks() {
                let bb = b
                    .get(ba.index)
                    .unwrap_or_else(|| panic!("block {:?} not allocated on the GPU", ba.index));
                assert_eq!(ba.changed, bb.changed, "block {:?} epoch", ba.index);
                assert_eq!(ba.surface, bb.surface, "block {:?} surface flag", ba.index);
                for z in 0..8 {
                    for y in 0..8 {
                        for x in 0..8 {
                            let (va, vb) =
                                (ba.value([x, y, z]).unwrap(), bb.value([x, y, z]).unwrap());
                            assert_eq!(
                                (va.observations, va.stamp),
                                (vb.observations, vb.stamp),
                                "block {:?} voxel {x} {y} {z}: {va:?} vs {vb:?}",
                                ba.index
                            );
                            if va.weight > 0.0 {
                                p.observed += 1;
                            }
                            if va.distance.to_bits() == vb.distance.to_bits()
                                && va.weight.to_bits() == vb.weight.to_bits()
                            {
                                p.exact += 1;
                                continue;
                            }
                            p.max_distance = p.max_distance.max((va.distance - vb.distance).abs());
                            p.max_weight_rel = p.max_weight_rel.max(
                                (va.weight - vb.weight).abs() / va.weight.max(f32::MIN_POSITIVE),
                            );
                        }
                    }
                }
            }
            p
        })
        .unwrap()
    })
    .unwrap()
}

/// The counters both paths fill the same way.
fn counters(s: &IntegrationStats) -> [u64; 7] {
    [
        s.pixels as u64,
        s.surface_rays as u64,
        s.clearing_rays as u64,
        s.skipped_invalid as u64,
        s.skipped_short as u64,
        s.voxel_updates,
        s.cells_projected as u64,
    ]
}

/// Fuses `frames` (depth from `world` at each pose) into the twin and the
/// GPU map (30 000 blocks, at most `page_blocks` in a device buffer),
/// comparing after every frame: every voxel the same bits, then the same
/// mesh. Returns the last comparison.
fn check_parity(
    ctx: &Context,
    world: &World,
    g: EquirectGrid,
    cfg: IntegratorConfig,
    frames: &[Se3],
    page_blocks: usize,
) -> Parity {
    let mut twin = HostTsdf::new(g, cfg, Strategy::Projective, 30_000).unwrap();
    let mut gpu = match VulkanTsdf::with_page_limit(ctx, g, cfg, 30_000, page_blocks) {
        Ok(m) => m,
        Err(GpuTsdfError::Vulkan(VkError::NoVulkan(m))) => {
            skip(&m);
            return Parity::default();
        }
        Err(e) => panic!("VulkanTsdf: {e}"),
    };
    eprintln!("{} voxel pages", gpu.pages());
    let mut last = Parity::default();
    for (k, pose) in frames.iter().enumerate() {
        let depth = omnidepth(world, &g, pose);
        let a = twin
            .integrate(&depth, DepthEncoding::InverseDepth, None, pose)
            .unwrap();
        let (b, _) = gpu
            .integrate(&depth, DepthEncoding::InverseDepth, None, pose)
            .unwrap();
        assert_eq!(counters(&a), counters(&b), "frame {k}: {a:?} vs {b:?}");
        assert_eq!(a.voxels_dropped, 0);
        last = compare(&mut twin, gpu.map());
        eprintln!("frame {k}: {last:?}");
        // Bit-exact: every voxel of every block.
        assert_eq!(
            last.exact,
            last.blocks * 512,
            "frame {k}: distances up to {} m and weights up to {} (relative) apart",
            last.max_distance,
            last.max_weight_rel
        );
    }
    // And so the same mesh.
    let ma = twin.mesh(&MeshConfig::default()).unwrap();
    let mb = gpu.map().mesh(&MeshConfig::default()).unwrap();
    assert_eq!(ma.vertices, mb.vertices);
    last
}

/// The floor and sphere of the map tests, the eight poses around and
/// above it, v = 0.1 m, carving to 8 m; device pages of 1 000 blocks, so
/// that the frames' blocks span several pages.
#[test]
fn vulkan_matches_the_projective_twin_on_plane_and_sphere() {
    let Some(ctx) = vulkan() else { return };
    let mut cfg = IntegratorConfig::new(0.1);
    cfg.max_ray_length = 8.0;
    let p = check_parity(&ctx, &plane_and_sphere(), grid(), cfg, &poses(), 1000);
    assert!(p.blocks > 5000 && p.observed > 100_000, "{p:?}");
}

/// Without carving, with the inverse-square weight and a weight cap that
/// is reached: the band-only segments, ρ per pixel and the cap.
#[test]
fn vulkan_matches_the_projective_twin_without_carving() {
    let Some(ctx) = vulkan() else { return };
    let mut cfg = IntegratorConfig::new(0.1);
    cfg.max_ray_length = 8.0;
    cfg.carve = false;
    cfg.weighting = omnislam_core::tsdf::Weighting::InverseSquare;
    cfg.max_weight = 2.0;
    let world = shapes_world(
        &[
            floor(1.2),
            Shape::Box {
                min: Vec3::new(-0.5, -0.5, 2.5),
                max: Vec3::new(0.5, 0.5, 3.5),
            },
        ],
        4.0,
        1,
    );
    let frames = [
        at(0.0, 0.0, 0.0, 0.0),
        at(0.4, -0.1, 0.2, 0.3),
        at(0.0, 0.0, 0.0, 0.0),
    ];
    let p = check_parity(&ctx, &world, grid(), cfg, &frames, usize::MAX);
    assert!(p.blocks > 50 && p.observed > 10_000, "{p:?}");
}

/// One frame of the urban street with ground-truth depth at the bench's
/// settings (v = 0.15 m, carving to 30 m).
#[test]
fn vulkan_matches_the_projective_twin_on_one_urban_frame() {
    use crate::sim::sequence::{sequence_poses, SequenceSpec};
    use crate::sim::{build_scene, SceneKind, SceneParams};
    let Some(ctx) = vulkan() else { return };
    let params = SceneParams::new(SceneKind::Urban, 7);
    let scene = build_scene(&params);
    let spec = SequenceSpec::new(params, 2);
    let g = spec.gt_grid();
    let poses: Vec<Se3> = sequence_poses(&scene, &spec)
        .into_iter()
        .map(|(_, p)| p)
        .take(1)
        .collect();
    let p = check_parity(
        &ctx,
        &scene.world,
        g,
        IntegratorConfig::new(0.15),
        &poses,
        usize::MAX,
    );
    assert!(p.blocks > 2000, "{p:?}");
}

/// A store too small for the frame: under skip-and-count the device fills
/// it, counts the refused blocks (once per frame each, the twin once per
/// visit) and updates the blocks it holds as the twin does (the twin
/// allocates in ray order, the device in flag-grid order, so only the
/// blocks both hold are compared); under the error policy the frame stops
/// with `StoreFull` before any voxel is updated.
#[test]
fn vulkan_with_a_full_store_skips_and_counts_or_stops() {
    use omnislam_core::tsdf::{FullPolicy, TsdfError};
    let Some(ctx) = vulkan() else { return };
    let mut cfg = IntegratorConfig::new(0.1);
    cfg.max_ray_length = 8.0;
    let pose = poses()[0];
    let depth = omnidepth(&plane_and_sphere(), &grid(), &pose);
    let mut twin = HostTsdf::new(grid(), cfg, Strategy::Projective, 300).unwrap();
    let mut gpu = VulkanTsdf::with_context(&ctx, grid(), cfg, 300).unwrap();
    let a = twin
        .integrate(&depth, DepthEncoding::InverseDepth, None, &pose)
        .unwrap();
    let (b, _) = gpu
        .integrate(&depth, DepthEncoding::InverseDepth, None, &pose)
        .unwrap();
    assert_eq!((twin.block_count(), gpu.map().block_count()), (300, 300));
    assert!(
        a.blocks_hit_full > 0 && b.blocks_hit_full > 0,
        "{a:?} {b:?}"
    );
    assert!(b.blocks_hit_full <= a.blocks_hit_full, "{a:?} {b:?}");
    assert!(b.voxel_updates > 0 && b.cells_projected == 300, "{b:?}");
    let mut common = 0;
    twin.with_store(|ta| {
        gpu.map()
            .with_store(|gb| {
                for blk in gb.blocks() {
                    let Some(tb) = ta.get(blk.index) else {
                        continue;
                    };
                    common += 1;
                    for z in 0..8 {
                        for y in 0..8 {
                            for x in 0..8 {
                                let (u, v) =
                                    (tb.value([x, y, z]).unwrap(), blk.value([x, y, z]).unwrap());
                                assert_eq!(
                                    (u.distance.to_bits(), u.weight.to_bits(), u.observations),
                                    (v.distance.to_bits(), v.weight.to_bits(), v.observations),
                                    "block {:?} voxel {x} {y} {z}",
                                    blk.index
                                );
                            }
                        }
                    }
                }
            })
            .unwrap()
    })
    .unwrap();
    assert!(common > 0);
    cfg.full_policy = FullPolicy::Error;
    let mut strict = VulkanTsdf::with_context(&ctx, grid(), cfg, 300).unwrap();
    match strict.integrate(&depth, DepthEncoding::InverseDepth, None, &pose) {
        Err(GpuTsdfError::Tsdf(TsdfError::StoreFull { capacity: 300 })) => {}
        other => panic!("{other:?}"),
    }
    assert_eq!(strict.map().block_count(), 300);
    assert_eq!(strict.map().observed_voxels(), 0);
}

/// The device mirrors its store slot for slot: a store changed outside
/// the GPU integration (here cleared) is refused at the next frame instead
/// of being updated from voxels it no longer holds.
#[test]
fn vulkan_refuses_a_store_changed_behind_its_back() {
    let Some(ctx) = vulkan() else { return };
    let mut cfg = IntegratorConfig::new(0.1);
    cfg.max_ray_length = 8.0;
    let pose = poses()[0];
    let depth = omnidepth(&plane_and_sphere(), &grid(), &pose);
    let mut gpu = VulkanTsdf::with_context(&ctx, grid(), cfg, 30_000).unwrap();
    gpu.integrate(&depth, DepthEncoding::InverseDepth, None, &pose)
        .unwrap();
    gpu.integrate(&depth, DepthEncoding::InverseDepth, None, &pose)
        .unwrap();
    gpu.map().with_store_mut(|s| s.clear()).unwrap();
    match gpu.integrate(&depth, DepthEncoding::InverseDepth, None, &pose) {
        Err(GpuTsdfError::Vulkan(VkError::BadInput(m))) => assert!(m.contains("changed"), "{m}"),
        other => panic!("{other:?}"),
    }
}
