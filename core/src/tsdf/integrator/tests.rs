//! Properties of every strategy on an analytic scene (a floor and a
//! sphere, depth rendered exactly here): surfaces within half a voxel,
//! carving of an object that left, the full-store policies, determinism.
//! The simulator-world versions (urban, watertightness) live in
//! `omnislam-sim`'s `map::tests`.

extern crate std;

use super::{Strategy, StrategyScratch};
use crate::math::{Se3, Vector3};
use crate::sweep::EquirectGrid;
use crate::tsdf::{
    extract_mesh, Block, BlockStore, DepthEncoding, DepthFrame, FullPolicy, IntegrationStats,
    IntegratorConfig, MergeSlot, MeshBuffers, MeshConfig, MeshVertex, ProjectivePixel, RayTable,
    TableSlot, TsdfError, WeldSlot,
};
use std::vec;
use std::vec::Vec;

type B = Block<8>;

/// Floor 1.6 m below the rig (+y is down), and optionally a sphere of
/// radius 1 m at (0, 0, 3).
#[derive(Clone, Copy)]
struct Scene {
    sphere: bool,
}

const FLOOR_Y: f64 = 1.6;
const CENTRE: [f64; 3] = [0.0, 0.0, 3.0];
const RADIUS: f64 = 1.0;

impl Scene {
    /// Distance along the unit `d` from `o` to the first surface.
    fn hit(&self, o: [f64; 3], d: [f64; 3]) -> Option<f64> {
        let mut best = None::<f64>;
        if d[1] > 1e-9 {
            let t = (FLOOR_Y - o[1]) / d[1];
            let (x, z) = (o[0] + t * d[0], o[2] + t * d[2]);
            if t > 0.0 && x.abs() < 50.0 && z.abs() < 50.0 {
                best = Some(t);
            }
        }
        if self.sphere {
            let oc = [0, 1, 2].map(|k| o[k] - CENTRE[k]);
            let b = oc[0] * d[0] + oc[1] * d[1] + oc[2] * d[2];
            let c = oc.iter().map(|x| x * x).sum::<f64>() - RADIUS * RADIUS;
            let disc = b * b - c;
            if disc >= 0.0 {
                let t = -b - libm::sqrt(disc);
                if t > 0.0 && best.is_none_or(|u| t < u) {
                    best = Some(t);
                }
            }
        }
        best
    }

    /// Distance from `p` to the nearest surface.
    fn distance(&self, p: [f64; 3]) -> f64 {
        let floor = (p[1] - FLOOR_Y).abs();
        if !self.sphere {
            return floor;
        }
        let r = libm::sqrt((0..3).map(|k| (p[k] - CENTRE[k]).powi(2)).sum::<f64>());
        floor.min((r - RADIUS).abs())
    }

    /// Inverse depth (1/m, 0 = nothing hit) of every pixel of `grid` from `pose`.
    fn render(&self, grid: &EquirectGrid, pose: &Se3) -> Vec<f32> {
        let o = pose.translation;
        let mut out = Vec::with_capacity(grid.len());
        for y in 0..grid.height {
            for x in 0..grid.width {
                let d = pose.rotation * grid.ray(x as f64, y as f64);
                let t = self.hit([o.x, o.y, o.z], [d.x, d.y, d.z]);
                out.push(t.map_or(0.0, |t| (1.0 / t) as f32));
            }
        }
        out
    }
}

fn at(x: f64, y: f64, z: f64, yaw: f64) -> Se3 {
    Se3::from_axis_angle_translation(&Vector3::new(0.0, yaw, 0.0), &Vector3::new(x, y, z))
}

/// Rigs around the sphere, two of them above it (its top is seen only from there).
fn poses() -> [Se3; 6] {
    [
        at(0.0, 0.0, 0.0, 0.0),
        at(1.0, -0.2, 0.5, 0.3),
        at(2.5, 0.0, 3.2, 1.2),
        at(-2.4, -0.3, 3.5, 2.0),
        at(-3.0, -2.2, 2.6, 0.7),
        at(2.8, -2.2, 3.6, -2.0),
    ]
}

/// A map's storage and the strategy's scratch, on the heap.
struct Map {
    grid: EquirectGrid,
    cfg: IntegratorConfig,
    strategy: Strategy,
    blocks: Vec<B>,
    table: Vec<TableSlot>,
    state: crate::tsdf::StoreState,
    merge: Vec<MergeSlot>,
    pixels: Vec<ProjectivePixel>,
    pyramid: Vec<[f32; 2]>,
}

impl Map {
    fn new(cfg: IntegratorConfig, strategy: Strategy, capacity: usize) -> Self {
        let grid = EquirectGrid::default();
        let [m, p, q] = strategy.scratch_lens(grid.width, grid.height);
        let mut blocks = vec![B::EMPTY; capacity];
        let mut table = vec![TableSlot::EMPTY; (capacity + 1).next_power_of_two() * 2];
        let state = BlockStore::new(&mut blocks, &mut table).unwrap().state();
        Self {
            grid,
            cfg,
            strategy,
            blocks,
            table,
            state,
            merge: vec![MergeSlot::EMPTY; m],
            pixels: vec![ProjectivePixel::EMPTY; p],
            pyramid: vec![[0.0; 2]; q],
        }
    }

    fn integrate(&mut self, scene: Scene, pose: &Se3) -> Result<IntegrationStats, TsdfError> {
        let depth = scene.render(&self.grid, pose);
        let (mut c, mut r) = (
            vec![[0.0; 2]; self.grid.width],
            vec![[0.0; 2]; self.grid.height],
        );
        let rays = RayTable::fill(&self.grid, &mut c, &mut r)?;
        let mut store = BlockStore::resume(&mut self.blocks, &mut self.table, self.state)?;
        let frame = DepthFrame {
            values: &depth,
            encoding: DepthEncoding::InverseDepth,
            confidence: None,
        };
        let mut scratch = StrategyScratch {
            merge: &mut self.merge,
            pixels: &mut self.pixels,
            pyramid: &mut self.pyramid,
        };
        let st = self
            .strategy
            .integrate(self.cfg, &mut scratch, &mut store, &frame, &rays, pose);
        self.state = store.state();
        st
    }

    fn store(&mut self) -> BlockStore<'_, 8> {
        BlockStore::resume(&mut self.blocks, &mut self.table, self.state).unwrap()
    }

    /// The mesh's vertices (positions, metres).
    fn mesh(&mut self) -> Vec<MeshVertex> {
        let v = self.cfg.voxel_size;
        let store = self.store();
        let n = 400_000;
        let mut vertices = vec![MeshVertex::default(); n];
        let mut triangles = vec![[0u32; 3]; 2 * n];
        let mut weld = vec![WeldSlot::EMPTY; (2 * n).next_power_of_two()];
        let mut order = vec![0u32; store.len()];
        let mut buf = MeshBuffers {
            vertices: &mut vertices,
            triangles: &mut triangles,
            weld: &mut weld,
            order: &mut order,
        };
        let counts = extract_mesh(&store, v, &MeshConfig::default(), &mut buf).unwrap();
        vertices.truncate(counts.vertices);
        vertices
    }
}

fn config(v: f32) -> IntegratorConfig {
    let mut cfg = IntegratorConfig::new(v);
    cfg.max_ray_length = 8.0;
    cfg
}

fn fused(strategy: Strategy, scene: Scene, poses: &[Se3]) -> Map {
    let mut map = Map::new(config(0.1), strategy, 30_000);
    for p in poses {
        let st = map.integrate(scene, p).unwrap();
        assert_eq!(st.voxels_dropped, 0);
    }
    map
}

/// Every strategy places the floor and the sphere within half a voxel:
/// at least 95 % of the mesh vertices (the rest lie where the surfaces
/// are seen only at grazing incidence or not at all, extrapolated from the
/// truncation band), the median within a quarter voxel.
#[test]
fn plane_and_sphere_within_half_a_voxel() {
    let scene = Scene { sphere: true };
    for strategy in Strategy::ALL {
        let mut map = fused(strategy, scene, &poses());
        let mesh = map.mesh();
        assert!(mesh.len() > 5000, "{strategy}: {} vertices", mesh.len());
        let mut e: Vec<f64> = mesh
            .iter()
            .map(|m| scene.distance(m.position.map(f64::from)))
            .collect();
        e.sort_by(f64::total_cmp);
        let v = 0.1;
        let within = e.iter().filter(|&&x| x <= v / 2.0).count() as f64 / e.len() as f64;
        assert!(within >= 0.95, "{strategy}: {within} within v/2");
        assert!(
            e[e.len() / 2] <= v / 4.0,
            "{strategy}: median {}",
            e[e.len() / 2]
        );
        let on_sphere = mesh
            .iter()
            .filter(|m| {
                let p = m.position.map(f64::from);
                let r = libm::sqrt((0..3).map(|k| (p[k] - CENTRE[k]).powi(2)).sum::<f64>());
                (r - RADIUS).abs() <= v / 2.0
            })
            .count();
        assert!(on_sphere > 1000, "{strategy}: {on_sphere} on the sphere");
    }
}

/// A sphere seen in three frames and gone in the next six (from all
/// sides) is carved away: at most 2 % of its vertices are left, and its
/// centre is free space.
#[test]
fn an_object_that_left_is_carved() {
    let poses = poses();
    for strategy in Strategy::ALL {
        let mut map = fused(strategy, Scene { sphere: true }, &poses[..3]);
        let near_sphere = |mesh: &[MeshVertex]| {
            mesh.iter()
                .filter(|m| {
                    let p = m.position.map(f64::from);
                    let r = libm::sqrt((0..3).map(|k| (p[k] - CENTRE[k]).powi(2)).sum::<f64>());
                    (r - RADIUS).abs() <= 0.15
                })
                .count()
        };
        let before = near_sphere(&map.mesh());
        assert!(before > 500, "{strategy}: {before}");
        for p in &poses {
            map.integrate(Scene { sphere: false }, p).unwrap();
        }
        let after = near_sphere(&map.mesh());
        assert!(after * 50 <= before, "{strategy}: {before} -> {after}");
        let centre = map.store().voxel([0, 0, 30]).unwrap();
        assert!(
            centre.distance > 0.0 && centre.weight > 0.0,
            "{strategy}: {centre:?}"
        );
    }
}

/// A store too small for a frame: skip-and-count integrates what fits and
/// counts the rest; the error policy stops with `StoreFull`; either way
/// the store stays consistent and meshes.
#[test]
fn a_full_store_is_skipped_and_counted_or_an_error() {
    let scene = Scene { sphere: true };
    let pose = Se3::identity();
    for strategy in Strategy::ALL {
        let mut map = Map::new(config(0.1), strategy, 50);
        let st = map.integrate(scene, &pose).unwrap();
        assert_eq!(map.state.len, 50);
        assert!(st.voxels_dropped > 0 && st.voxel_updates > 0, "{strategy}");
        assert!(st.rays_hit_full > 0 || st.blocks_hit_full > 0, "{strategy}");
        map.mesh();
        let mut cfg = config(0.1);
        cfg.full_policy = FullPolicy::Error;
        let mut strict = Map::new(cfg, strategy, 50);
        let r = strict.integrate(scene, &pose);
        assert_eq!(r, Err(TsdfError::StoreFull { capacity: 50 }), "{strategy}");
        assert_eq!(strict.state.len, 50);
        strict.mesh();
    }
}

/// The same frames give the same mesh, bit for bit.
#[test]
fn identical_input_gives_an_identical_mesh() {
    let scene = Scene { sphere: true };
    for strategy in Strategy::ALL {
        let a = fused(strategy, scene, &poses()[..2]).mesh();
        let b = fused(strategy, scene, &poses()[..2]).mesh();
        assert!(a.len() > 1000);
        let bits = |m: &[MeshVertex]| -> Vec<u32> {
            m.iter()
                .flat_map(|v| v.position.into_iter().chain(v.normal))
                .map(f32::to_bits)
                .collect()
        };
        assert!(bits(&a) == bits(&b), "{strategy}");
    }
}

/// The projective strategy's result does not depend on where its blocks
/// sit in the store nor on the order they are updated in (what lets the
/// Vulkan path allocate in its own order and update blocks in parallel):
/// the same two frames through its steps with the frame's blocks
/// allocated, then updated, in reverse order give the same voxels, change
/// epochs and surface flags, bit for bit.
#[test]
fn projective_result_does_not_depend_on_the_block_order() {
    use super::{for_each_frame_block, update_block, ProjectiveIntegrator};
    let scene = Scene { sphere: true };
    let poses = poses();
    let mut a = Map::new(config(0.1), Strategy::Projective, 30_000);
    let mut b = Map::new(config(0.1), Strategy::Projective, 30_000);
    let (mut c, mut r) = (vec![[0.0; 2]; b.grid.width], vec![[0.0; 2]; b.grid.height]);
    let rays = RayTable::fill(&b.grid, &mut c, &mut r).unwrap();
    for p in &poses[..2] {
        a.integrate(scene, p).unwrap();
        let depth = scene.render(&b.grid, p);
        let frame = DepthFrame {
            values: &depth,
            encoding: DepthEncoding::InverseDepth,
            confidence: None,
        };
        let mut store = BlockStore::resume(&mut b.blocks, &mut b.table, b.state).unwrap();
        let stamp = store.next_stamp();
        let epoch = store.epoch();
        let mut twin = ProjectiveIntegrator::new(b.cfg, &mut b.pixels, &mut b.pyramid).unwrap();
        let mut stats = IntegrationStats::default();
        let pf = twin
            .prepare::<8>(&frame, &rays, p, stamp, epoch, &mut stats)
            .unwrap();
        let mut visited = Vec::new();
        for_each_frame_block(&pf, twin.pixels(), &rays, |bi| {
            visited.push(bi);
            Ok::<(), ()>(())
        })
        .unwrap();
        for &bi in visited.iter().rev() {
            let pos = store.find_or_insert(bi).unwrap();
            store.block_mut(pos).unwrap().changed = epoch;
        }
        for blk in store.blocks_mut().iter_mut().rev() {
            if blk.changed == epoch {
                update_block(&pf, twin.pixels(), &rays, blk);
            }
        }
        b.state = store.state();
    }
    let (sa, sb) = (a.store(), b.store());
    assert_eq!(sa.len(), sb.len());
    assert!(sa.len() > 1000, "{} blocks", sa.len());
    let mut differently_placed = 0;
    for (pos, ba) in sa.blocks().iter().enumerate() {
        let bb = sb.get(ba.index).unwrap();
        differently_placed += usize::from(sb.blocks()[pos].index != ba.index);
        assert_eq!((ba.changed, ba.surface), (bb.changed, bb.surface));
        for z in 0..8 {
            for y in 0..8 {
                for x in 0..8 {
                    let (u, v) = (ba.value([x, y, z]).unwrap(), bb.value([x, y, z]).unwrap());
                    assert_eq!(
                        (u.distance.to_bits(), u.weight.to_bits()),
                        (v.distance.to_bits(), v.weight.to_bits()),
                        "{:?} {x} {y} {z}",
                        ba.index
                    );
                    assert_eq!((u.observations, u.stamp), (v.observations, v.stamp));
                }
            }
        }
    }
    assert!(differently_placed > sa.len() / 2, "{differently_placed}");
}
