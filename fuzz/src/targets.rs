//! The fuzz targets: one per reader of outside data. Each says what it
//! reads, its input cap, its allocation bound, its dictionary, how its seeds
//! are made, and runs one input through the reader, panicking when an
//! invariant of a successful read does not hold (a reader's own panic is a
//! bug found too).

use anyhow::Context;
use omnislam_board::v4l2::format::{from_grey, to_grey, PixelFormat};
use omnislam_core::image::ImageView;
use omnislam_sim::calib::{self, kalibr, ocamcalib, omnimvs, RigConfig};
use omnislam_sim::dataset::{decode_grey, Dataset, DatasetWriter};
use omnislam_sim::depth::net_weights::NetWeights;
use omnislam_sim::depth::safetensors::{write_f32, Safetensors, SafetensorsError};
use omnislam_sim::io::depth_output::DepthMeta;
use omnislam_sim::io::tiff_f32::decode_tiff_f32;
use omnislam_sim::io::{tum, write_tiff_f32, MapF32, TumPose};
use omnislam_sim::map::ply::{parse_ply, ply_bytes, Mesh};
use std::path::{Path, PathBuf};

/// A named seed input.
pub type Seed = (String, Vec<u8>);

/// One reader under test.
pub trait Target {
    /// The name on the command line and of the corpus folder.
    fn name(&self) -> &'static str;
    /// What it reads.
    fn about(&self) -> &'static str;
    /// The largest input tried, bytes.
    fn max_len(&self) -> usize {
        1 << 16
    }
    /// The most bytes the reader may hold live at once for an input of
    /// `len` bytes (beyond this the run counts as a failure).
    fn alloc_bound(&self, len: usize) -> usize {
        (1 << 20) + TEXT_ALLOC_RATIO * len
    }
    /// Words worth inserting.
    fn dict(&self) -> &'static [&'static [u8]] {
        &[]
    }
    /// The seed inputs: the real files in `samples` (`../shared/data`) where
    /// given, and what the project itself writes.
    fn seeds(&self, samples: Option<&Path>) -> anyhow::Result<Vec<Seed>>;
    /// Runs `input` through the reader.
    fn run(&mut self, input: &[u8]);
}

/// The live bytes a text reader may hold per byte of input: a parsed YAML
/// or JSON tree of short scalars, token lists and error messages stay well
/// below this.
pub const TEXT_ALLOC_RATIO: usize = 256;

/// The live bytes an image reader may hold per byte of input: the decoders'
/// worst compression ratio ([`omnislam_sim::dataset::MAX_IMAGE_DECODE_RATIO`])
/// plus a grey copy.
pub const IMAGE_ALLOC_RATIO: usize = 2 * omnislam_sim::dataset::MAX_IMAGE_DECODE_RATIO as usize;

/// Every target, in the order of `omnislam-fuzz list`.
pub fn all() -> Vec<Box<dyn Target>> {
    vec![
        Box::new(OmniMvsConfig),
        Box::new(KalibrCamchain),
        Box::new(OcamCalibResults),
        Box::new(OcamRig::default()),
        Box::new(Tum),
        Box::new(Ply),
        Box::new(DepthJson),
        Box::new(TiffF32),
        Box::new(PngGrey),
        Box::new(DatasetDir::default()),
        Box::new(V4l2Frame),
        Box::new(SafetensorsFile),
    ]
}

/// The target called `name`.
pub fn by_name(name: &str) -> Option<Box<dyn Target>> {
    all().into_iter().find(|t| t.name() == name)
}

const YAML_DICT: &[&[u8]] = &[
    b"cameras:\n",
    b"- ",
    b": ",
    b"[",
    b"]",
    b"{",
    b"}",
    b",",
    b"&a ",
    b"*a",
    b"<<: *a",
    b"!!binary ",
    b"!!str ",
    b"~",
    b"null",
    b"\"",
    b"'",
    b"|\n",
    b">\n",
    b"---\n",
    b"...\n",
    b"? ",
    b"%YAML 1.2\n",
    b"\t",
    b"model: ocam",
    b"model: ",
    b"poly: ",
    b"inv_poly: ",
    b"center: ",
    b"affine: ",
    b"image_size: ",
    b"pose: ",
    b"max_fov: ",
    b"cam_id: ",
    b"img_fmt: ",
    b"dataset: ",
    b"start: ",
    b"step: ",
    b"end: ",
    b"invalid_mask: ",
    b"omnimvs_sweep_min_depth: ",
    b"cam0:\n",
    b"cam1:\n",
    b"cam4:\n",
    b"T_cn_cnm1:\n",
    b"camera_model: ",
    b"distortion_model: ",
    b"distortion_coeffs: ",
    b"intrinsics: ",
    b"resolution: ",
    b"ds",
    b"eucm",
    b"pinhole",
    b"omni",
    b"equidistant",
    b"radtan",
    b"none",
    b"%d",
    b"%05d",
    b"%0999999d",
    b"%s",
    b"%%",
    b"../",
    b"/",
];

/// The config of the real sample `name`, if present.
fn sample_text(samples: Option<&Path>, rel: &str) -> Option<Seed> {
    let dir = samples?;
    let path = dir.join(rel);
    let bytes = std::fs::read(&path).ok()?;
    Some((rel.replace('/', "_"), bytes))
}

/// The real OmniMVS configs and the default rig as the project writes it.
fn config_seeds(samples: Option<&Path>) -> Vec<Seed> {
    let mut seeds: Vec<Seed> = ["itbt_sample/config.yaml", "sunny_single/config.yaml"]
        .iter()
        .filter_map(|rel| sample_text(samples, rel))
        .collect();
    seeds.push((
        "default_rig.yaml".into(),
        omnimvs::format_config(&calib::default_rig()).into_bytes(),
    ));
    seeds
}

/// The rigs of the seeds that parse, for seeds of other formats.
fn seed_rigs(samples: Option<&Path>) -> Vec<RigConfig> {
    config_seeds(samples)
        .iter()
        .filter_map(|(_, b)| {
            let text = std::str::from_utf8(b).ok()?;
            omnimvs::parse_config(text, Path::new("config.yaml")).ok()
        })
        .collect()
}

/// A fresh scratch folder of this process for `what`.
fn scratch(what: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("omnislam-fuzz-{}-{what}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::create_dir_all(&dir);
    dir
}

/// Checks what every successfully read rig must satisfy.
fn check_rig(rig: &RigConfig) {
    assert!(
        !rig.cameras.is_empty(),
        "a rig without cameras was accepted"
    );
    assert!(
        rig.min_depth.is_finite() && rig.min_depth > 0.0,
        "min_depth {}",
        rig.min_depth
    );
    // A validated rig converts to the core's rig or says why not.
    let _ = rig.rig();
}

/// OmniMVS `config.yaml`.
struct OmniMvsConfig;

impl Target for OmniMvsConfig {
    fn name(&self) -> &'static str {
        "omnimvs-config"
    }
    fn about(&self) -> &'static str {
        "OmniMVS config.yaml (calib::omnimvs::parse_config)"
    }
    fn dict(&self) -> &'static [&'static [u8]] {
        YAML_DICT
    }
    fn seeds(&self, samples: Option<&Path>) -> anyhow::Result<Vec<Seed>> {
        Ok(config_seeds(samples))
    }
    fn run(&mut self, input: &[u8]) {
        let Ok(text) = std::str::from_utf8(input) else {
            return;
        };
        if let Ok(rig) = omnimvs::parse_config(text, Path::new("config.yaml")) {
            check_rig(&rig);
            // What the project writes it reads back.
            let again =
                omnimvs::parse_config(&omnimvs::format_config(&rig), Path::new("again.yaml"))
                    .unwrap_or_else(|e| panic!("a config it wrote does not read back: {e}"));
            assert_eq!(again.cameras.len(), rig.cameras.len());
        }
    }
}

/// Kalibr `camchain.yaml`.
struct KalibrCamchain;

/// A four-camera camchain (DS, EUCM, KB, omni): the seed, and the fixture
/// `host_sim/tests/calib_formats.rs` checks the reader's rig against.
const CAMCHAIN: &str = include_str!("../corpus/kalibr-camchain/camchain.yaml");

impl Target for KalibrCamchain {
    fn name(&self) -> &'static str {
        "kalibr-camchain"
    }
    fn about(&self) -> &'static str {
        "Kalibr camchain.yaml (calib::kalibr::parse_camchain)"
    }
    fn dict(&self) -> &'static [&'static [u8]] {
        YAML_DICT
    }
    fn seeds(&self, _: Option<&Path>) -> anyhow::Result<Vec<Seed>> {
        Ok(vec![("camchain.yaml".into(), CAMCHAIN.as_bytes().to_vec())])
    }
    fn run(&mut self, input: &[u8]) {
        let Ok(text) = std::str::from_utf8(input) else {
            return;
        };
        if let Ok(rig) = kalibr::parse_camchain(text, Path::new("camchain.yaml")) {
            check_rig(&rig);
        }
    }
}

const OCAM_DICT: &[&[u8]] = &[
    b"#", b"\n", b" ", b"\t", b"-", b".", b"e", b"E", b"nan", b"inf",
];

/// OCamCalib `calib_results.txt`.
struct OcamCalibResults;

/// The OCam models of the seed rigs as the project writes them.
fn ocam_seeds(samples: Option<&Path>) -> Vec<Seed> {
    let mut out = Vec::new();
    for (r, rig) in seed_rigs(samples).iter().enumerate() {
        for (k, cam) in rig.cameras.iter().enumerate() {
            if let omnislam_core::camera::Camera::Ocam(m) = &cam.model {
                out.push((
                    format!("rig{r}_cam{}.txt", k + 1),
                    ocamcalib::format_calib_results(m).into_bytes(),
                ));
            }
        }
    }
    out
}

impl Target for OcamCalibResults {
    fn name(&self) -> &'static str {
        "ocam-calib-results"
    }
    fn about(&self) -> &'static str {
        "OCamCalib calib_results.txt (calib::ocamcalib::parse_calib_results)"
    }
    fn dict(&self) -> &'static [&'static [u8]] {
        OCAM_DICT
    }
    fn seeds(&self, samples: Option<&Path>) -> anyhow::Result<Vec<Seed>> {
        Ok(ocam_seeds(samples))
    }
    fn run(&mut self, input: &[u8]) {
        let Ok(text) = std::str::from_utf8(input) else {
            return;
        };
        let _ = ocamcalib::parse_calib_results(
            text,
            Path::new("calib_results.txt"),
            220f64.to_radians(),
        );
    }
}

/// OCamCalib rig file naming four `calib_results.txt` of a scratch folder.
#[derive(Default)]
struct OcamRig {
    dir: Option<PathBuf>,
}

const RIG_FILE: &str = "# path rx ry rz tx ty tz [max_fov_deg]
min_depth 0.5
cam1.txt 0.0529 0.7412 0.0298 0.1485 -0.0001 0.1472
cam2.txt 0.0 2.3 0.0 -0.15 0.0 0.15 220
cam3.txt 0.0 -2.3 0.0 -0.15 0.0 -0.15
cam4.txt 0.0 -0.78 0.0 0.15 0.0 -0.15 200.5
";

impl Target for OcamRig {
    fn name(&self) -> &'static str {
        "ocam-rig"
    }
    fn about(&self) -> &'static str {
        "OCamCalib rig file (calib::parse_rig_text, reading four calib_results.txt)"
    }
    fn dict(&self) -> &'static [&'static [u8]] {
        &[
            b"cam1.txt",
            b"cam2.txt",
            b"min_depth ",
            b"#",
            b"\n",
            b" ",
            b"cameras:",
            b"cam0:",
        ]
    }
    fn seeds(&self, _: Option<&Path>) -> anyhow::Result<Vec<Seed>> {
        Ok(vec![("rig.txt".into(), RIG_FILE.as_bytes().to_vec())])
    }
    fn run(&mut self, input: &[u8]) {
        let dir = self.dir.get_or_insert_with(|| {
            let dir = scratch("ocam-rig");
            let samples = omnislam_sim::samples::samples_dir();
            let models = ocam_seeds(samples.as_deref());
            for (k, (_, text)) in models.iter().take(4).enumerate() {
                let _ = std::fs::write(dir.join(format!("cam{}.txt", k + 1)), text);
            }
            dir
        });
        let Ok(text) = std::str::from_utf8(input) else {
            return;
        };
        if let Ok(rig) = calib::parse_rig_text(text, &dir.join("rig.txt")) {
            check_rig(&rig);
        }
    }
}

impl Drop for OcamRig {
    fn drop(&mut self) {
        if let Some(dir) = &self.dir {
            let _ = std::fs::remove_dir_all(dir);
        }
    }
}

/// TUM trajectory.
struct Tum;

impl Target for Tum {
    fn name(&self) -> &'static str {
        "tum"
    }
    fn about(&self) -> &'static str {
        "TUM trajectory (io::tum::parse_tum)"
    }
    fn dict(&self) -> &'static [&'static [u8]] {
        OCAM_DICT
    }
    fn seeds(&self, _: Option<&Path>) -> anyhow::Result<Vec<Seed>> {
        let poses: Vec<TumPose> = (0..5)
            .map(|k| {
                let a = 0.3 * k as f64;
                TumPose {
                    t: 0.1 * k as f64,
                    T_world_rig: omnislam_core::math::Se3::from_axis_angle_translation(
                        &omnislam_core::math::Vector3::new(0.0, a, 0.1),
                        &omnislam_core::math::Vector3::new(a, -1.0, 2.5e-3),
                    ),
                }
            })
            .collect();
        let mut text = String::from("# timestamp x y z qx qy qz qw\n");
        text.push_str(&tum::format_tum(&poses));
        Ok(vec![("trajectory.tum".into(), text.into_bytes())])
    }
    fn run(&mut self, input: &[u8]) {
        let Ok(text) = std::str::from_utf8(input) else {
            return;
        };
        if let Ok(poses) = tum::parse_tum(text, "fuzz.tum") {
            for p in &poses {
                assert!(p.t.is_finite());
                let q = p.T_world_rig.rotation.quaternion();
                let n = q.norm();
                assert!((n - 1.0).abs() < 1e-6, "rotation of norm {n} read");
            }
        }
    }
}

/// PLY, binary and ASCII.
struct Ply;

fn small_mesh() -> Mesh {
    Mesh {
        vertices: vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [1.0, 1.0, 0.5],
        ],
        normals: vec![[0.0, 0.0, 1.0]; 4],
        triangles: vec![[0, 1, 2], [2, 1, 3]],
    }
}

const PLY_ASCII: &str = "ply
format ascii 1.0
comment written by hand
element vertex 4
property float x
property float y
property float z
property uchar red
element face 2
property list uchar int vertex_indices
element edge 1
property int vertex1
property int vertex2
end_header
0 0 0 255
1 0 0 0
0 1 0 7
1 1 0.5 9
3 0 1 2
4 0 1 3 2
0 1
";

impl Target for Ply {
    fn name(&self) -> &'static str {
        "ply"
    }
    fn about(&self) -> &'static str {
        "PLY mesh, binary little-endian and ASCII (map::ply::parse_ply)"
    }
    fn dict(&self) -> &'static [&'static [u8]] {
        &[
            b"element vertex ",
            b"element face ",
            b"property float x\n",
            b"property double nx\n",
            b"property list uchar int vertex_indices\n",
            b"property list uint uint vertex_index\n",
            b"format ascii 1.0\n",
            b"format binary_little_endian 1.0\n",
            b"end_header\n",
            b"comment ",
            b"property uchar ",
            b"element ",
            b"\n",
        ]
    }
    fn seeds(&self, _: Option<&Path>) -> anyhow::Result<Vec<Seed>> {
        Ok(vec![
            ("binary.ply".into(), ply_bytes(&small_mesh())),
            ("ascii.ply".into(), PLY_ASCII.as_bytes().to_vec()),
        ])
    }
    fn run(&mut self, input: &[u8]) {
        if let Ok(mesh) = parse_ply(input) {
            let n = mesh.vertices.len() as u64;
            for t in &mesh.triangles {
                assert!(
                    t.iter().all(|&i| u64::from(i) < n),
                    "face index {t:?} of {n} vertices"
                );
            }
            assert!(mesh.normals.is_empty() || mesh.normals.len() == mesh.vertices.len());
            let again = parse_ply(&ply_bytes(&mesh))
                .unwrap_or_else(|e| panic!("a mesh it wrote does not read back: {e}"));
            assert_eq!(again.triangles, mesh.triangles);
        }
    }
}

/// `depth.json` of a depth-output folder.
struct DepthJson;

const DEPTH_JSON: &str = r#"{
  "width": 640,
  "height": 160,
  "ndepth": 192,
  "inv_min": 0.0,
  "inv_max": 2.0,
  "max_latitude_deg": 45.0,
  "backend": "cpu",
  "data": "../shared/data/itbt_sample",
  "frames": [1, 2, 3],
  "params": {"cost": "census", "sgm": true, "p1": 0.03, "nested": {"a": [1, 2.5, null]}}
}
"#;

impl Target for DepthJson {
    fn name(&self) -> &'static str {
        "depth-json"
    }
    fn about(&self) -> &'static str {
        "depth.json of a depth output (io::depth_output::DepthMeta::parse)"
    }
    fn dict(&self) -> &'static [&'static [u8]] {
        &[
            b"{",
            b"}",
            b"[",
            b"]",
            b"\"",
            b":",
            b",",
            b"null",
            b"true",
            b"\\u0000",
            b"\"frames\": ",
        ]
    }
    fn seeds(&self, _: Option<&Path>) -> anyhow::Result<Vec<Seed>> {
        Ok(vec![("depth.json".into(), DEPTH_JSON.as_bytes().to_vec())])
    }
    fn run(&mut self, input: &[u8]) {
        let Ok(text) = std::str::from_utf8(input) else {
            return;
        };
        if let Ok(meta) = DepthMeta::parse(text, Path::new("depth.json")) {
            assert!(meta.ndepth >= 2 && meta.inv_max > meta.inv_min);
        }
    }
}

/// Single-channel float TIFF (ground truth and depth outputs).
struct TiffF32;

fn tiff_bytes(map: &MapF32) -> anyhow::Result<Vec<u8>> {
    let dir = scratch("tiff-seed");
    let path = dir.join("map.tiff");
    write_tiff_f32(&path, map)?;
    let bytes = std::fs::read(&path)?;
    let _ = std::fs::remove_dir_all(&dir);
    Ok(bytes)
}

fn compressed_tiff(
    map: &MapF32,
    f64_samples: bool,
    compression: tiff::encoder::Compression,
) -> anyhow::Result<Vec<u8>> {
    use tiff::encoder::{colortype, TiffEncoder};
    let mut out = std::io::Cursor::new(Vec::new());
    let mut enc = TiffEncoder::new(&mut out)?.with_compression(compression);
    let (w, h) = (map.width as u32, map.height as u32);
    if f64_samples {
        let data: Vec<f64> = map.data.iter().map(|&v| f64::from(v)).collect();
        enc.write_image::<colortype::Gray64Float>(w, h, &data)?;
    } else {
        enc.write_image::<colortype::Gray32Float>(w, h, &map.data)?;
    }
    Ok(out.into_inner())
}

fn gradient(width: usize, height: usize) -> MapF32 {
    let mut m = MapF32::filled(width, height, 0.0);
    for (i, v) in m.data.iter_mut().enumerate() {
        *v = (i % 7) as f32 * 0.25 + (i / width) as f32 * 0.01;
    }
    m
}

impl Target for TiffF32 {
    fn name(&self) -> &'static str {
        "tiff-f32"
    }
    fn about(&self) -> &'static str {
        "float32/64 grey TIFF (io::tiff_f32::decode_tiff_f32)"
    }
    fn alloc_bound(&self, len: usize) -> usize {
        (1 << 20) + IMAGE_ALLOC_RATIO * len
    }
    fn seeds(&self, _: Option<&Path>) -> anyhow::Result<Vec<Seed>> {
        use tiff::encoder::Compression;
        let m = gradient(24, 9);
        Ok(vec![
            ("written.tiff".into(), tiff_bytes(&m)?),
            (
                "deflate32.tiff".into(),
                compressed_tiff(&m, false, Compression::Deflate(Default::default()))?,
            ),
            (
                "lzw64.tiff".into(),
                compressed_tiff(&gradient(5, 3), true, Compression::Lzw)?,
            ),
        ])
    }
    fn run(&mut self, input: &[u8]) {
        if let Ok(m) = decode_tiff_f32(input, "fuzz.tiff") {
            assert_eq!(m.data.len(), m.width * m.height);
        }
    }
}

/// PNG (and TIFF) images decoded to grey, as the dataset reader loads them.
struct PngGrey;

/// A `w × h` crop of the first image of a real sample, as an RGB or grey PNG.
fn sample_crop(samples: Option<&Path>, rel: &str, w: u32, h: u32) -> Option<Vec<u8>> {
    let img = image::open(samples?.join(rel)).ok()?;
    let (iw, ih) = (img.width(), img.height());
    let crop = img.crop_imm(iw / 2, ih / 2, w, h);
    let mut out = std::io::Cursor::new(Vec::new());
    crop.write_to(&mut out, image::ImageFormat::Png).ok()?;
    Some(out.into_inner())
}

fn grey_png(w: u32, h: u32) -> anyhow::Result<Vec<u8>> {
    let img = image::GrayImage::from_fn(w, h, |x, y| image::Luma([(x * 13 + y * 7) as u8]));
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png)?;
    Ok(out.into_inner())
}

/// Rewrites the CRC of every PNG chunk so that mutations of a chunk's body
/// reach the decoder instead of failing its checksum.
fn fix_png_crcs(data: &mut [u8]) {
    if data.len() < 8 || &data[..8] != b"\x89PNG\r\n\x1a\n" {
        return;
    }
    let mut at = 8;
    while at + 12 <= data.len() {
        let len = u32::from_be_bytes([data[at], data[at + 1], data[at + 2], data[at + 3]]) as usize;
        let end = match (at + 8).checked_add(len) {
            Some(e) if e + 4 <= data.len() => e,
            _ => return,
        };
        let crc = crc32(&data[at + 4..end]);
        data[end..end + 4].copy_from_slice(&crc.to_be_bytes());
        at = end + 4;
    }
}

/// CRC-32 (IEEE), bitwise.
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in bytes {
        c ^= u32::from(b);
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

impl Target for PngGrey {
    fn name(&self) -> &'static str {
        "png-grey"
    }
    fn about(&self) -> &'static str {
        "PNG decoded to grey (dataset::decode_grey, as load_grey); chunk CRCs repaired after mutation"
    }
    fn alloc_bound(&self, len: usize) -> usize {
        (1 << 20) + IMAGE_ALLOC_RATIO * len
    }
    fn dict(&self) -> &'static [&'static [u8]] {
        &[
            b"IHDR",
            b"IDAT",
            b"IEND",
            b"PLTE",
            b"tRNS",
            b"\x00\x00\x00\x00",
            b"\xff\xff\xff\xff",
        ]
    }
    fn seeds(&self, samples: Option<&Path>) -> anyhow::Result<Vec<Seed>> {
        let mut seeds = vec![("grey.png".into(), grey_png(16, 9)?)];
        for rel in ["itbt_sample/cam1/00001.png", "sunny_single/cam1/0001.png"] {
            if let Some(b) = sample_crop(samples, rel, 24, 16) {
                seeds.push((format!("crop_{}", rel.replace('/', "_")), b));
            }
        }
        Ok(seeds)
    }
    fn run(&mut self, input: &[u8]) {
        let mut data = input.to_vec();
        fix_png_crcs(&mut data);
        if let Ok(g) = decode_grey(&data, Path::new("fuzz.png")) {
            assert_eq!(g.data.len(), g.width * g.height);
        }
    }
}

/// A dataset folder: the fuzzed `config.yaml` over a scratch dataset the
/// project's writer made (four cameras, three frames, masks, ground truth),
/// then the first frame set, the masks and the ground truth it finds loaded.
#[derive(Default)]
struct DatasetDir {
    dir: Option<PathBuf>,
}

/// Writes the scratch dataset; returns its config as the writer wrote it.
fn write_dataset(dir: &Path) -> anyhow::Result<Vec<u8>> {
    let rig = calib::default_rig();
    let w = DatasetWriter::create(dir, &rig, 3)?;
    let (iw, ih) = (16, 12);
    let px: Vec<u8> = (0..iw * ih).map(|i| (i * 5) as u8).collect();
    for cam in 0..rig.cameras.len() {
        for number in 1..=3 {
            w.write_image(cam, number, &px, iw, ih)?;
        }
        w.write_mask(cam, &vec![0; iw * ih], iw, ih)?;
    }
    w.write_gt_inverse_depth(1, &gradient(8, 4))?;
    let pose = TumPose {
        t: 0.0,
        T_world_rig: omnislam_core::math::Se3::identity(),
    };
    w.write_trajectory(&[pose, pose, pose])?;
    std::fs::read(dir.join("config.yaml")).context("the writer's config.yaml")
}

impl Target for DatasetDir {
    fn name(&self) -> &'static str {
        "dataset"
    }
    fn about(&self) -> &'static str {
        "dataset folder: config.yaml, frame discovery, PNG frames and masks, TIFF ground truth, TUM (dataset::Dataset)"
    }
    fn alloc_bound(&self, len: usize) -> usize {
        (4 << 20) + TEXT_ALLOC_RATIO * len
    }
    fn dict(&self) -> &'static [&'static [u8]] {
        YAML_DICT
    }
    fn seeds(&self, samples: Option<&Path>) -> anyhow::Result<Vec<Seed>> {
        let dir = scratch("dataset-seed");
        let mut seeds = vec![("written_config.yaml".into(), write_dataset(&dir)?)];
        let _ = std::fs::remove_dir_all(&dir);
        seeds.extend(config_seeds(samples));
        Ok(seeds)
    }
    fn run(&mut self, input: &[u8]) {
        let dir = self.dir.get_or_insert_with(|| {
            let dir = scratch("dataset");
            let _ = write_dataset(&dir);
            dir
        });
        if std::fs::write(dir.join("config.yaml"), input).is_err() {
            return;
        }
        let Ok(ds) = Dataset::open(dir) else {
            return;
        };
        for index in 0..ds.len().min(1) {
            let _ = ds.load_frame_set(index);
            let _ = ds.load_gt_inverse_depth(index);
        }
        for cam in 0..ds.config.cameras.len() {
            let _ = ds.load_mask(cam);
        }
        let _ = ds.load_gt_trajectory();
        let _ = ds.scene_json();
    }
}

impl Drop for DatasetDir {
    fn drop(&mut self) {
        if let Some(dir) = &self.dir {
            let _ = std::fs::remove_dir_all(dir);
        }
    }
}

/// V4L2 frame decoding: a frame of a format, size and stride taken from the
/// input's first 9 bytes (format selector and stride shift, width and height
/// u16 LE, stride u32 LE), the rest being the driver's buffer.
struct V4l2Frame;

/// The header of a [`V4l2Frame`] input: format selector, width, height
/// (u16 LE) and stride (u32 LE).
fn v4l2_input(format: u8, width: u16, height: u16, stride: u32, buf: &[u8]) -> Vec<u8> {
    let mut v = vec![format];
    v.extend_from_slice(&width.to_le_bytes());
    v.extend_from_slice(&height.to_le_bytes());
    v.extend_from_slice(&stride.to_le_bytes());
    v.extend_from_slice(buf);
    v
}

impl Target for V4l2Frame {
    fn name(&self) -> &'static str {
        "v4l2-frame"
    }
    fn about(&self) -> &'static str {
        "V4L2 frame decoding: GREY/Y16/YUYV with any size and stride (board::v4l2::format, ImageView)"
    }
    fn seeds(&self, _: Option<&Path>) -> anyhow::Result<Vec<Seed>> {
        let buf = |n: usize| -> Vec<u8> { (0..n).map(|i| (i * 3) as u8).collect() };
        Ok(vec![
            (
                "grey_32x8_s32.bin".into(),
                v4l2_input(0, 32, 8, 32, &buf(32 * 8)),
            ),
            (
                "grey_30x8_s40.bin".into(),
                v4l2_input(0, 30, 8, 40, &buf(40 * 7 + 30)),
            ),
            (
                "y16_16x6_s40.bin".into(),
                v4l2_input(1, 16, 6, 40, &buf(40 * 6)),
            ),
            (
                "yuyv_20x5_s40.bin".into(),
                v4l2_input(2, 20, 5, 40, &buf(40 * 5)),
            ),
        ])
    }
    fn run(&mut self, input: &[u8]) {
        if input.len() < 9 {
            return;
        }
        let format = match input[0] % 3 {
            0 => PixelFormat::Grey,
            1 => PixelFormat::Y16,
            _ => PixelFormat::Yuyv,
        };
        let width = usize::from(u16::from_le_bytes([input[1], input[2]]));
        let height = usize::from(u16::from_le_bytes([input[3], input[4]]));
        // The format byte's upper six bits shift the stride up to the
        // whole `usize`, where a size computed unchecked would wrap.
        let shift = u32::from(input[0] >> 2);
        let stride = (u64::from(u32::from_le_bytes([input[5], input[6], input[7], input[8]]))
            << shift.min(32)) as usize;
        let src = &input[9..];
        // The capture allocates the grey frame from the negotiated format
        // (bounded by the driver); here only sizes the source could fill.
        let pixels = width.checked_mul(height).filter(|&n| n <= src.len());
        if let Some(n) = pixels {
            let mut grey = vec![0u8; n];
            if to_grey(format, src, width, height, stride, &mut grey).is_ok() {
                let mut back = vec![0u8; src.len()];
                from_grey(format, &grey, width, height, stride, &mut back)
                    .unwrap_or_else(|e| panic!("to_grey accepted what from_grey refuses: {e}"));
            }
        }
        // Zero-copy GREY frames view the driver buffer as it is.
        if let Ok(view) = ImageView::new(src, width, height, stride) {
            if width > 0 && height > 0 {
                let _ = view.get(width - 1, height - 1);
                let _ = view.row(height - 1);
            }
        }
    }
}

/// A network's weights: the safetensors reader and the loader that checks
/// them against the architecture.
struct SafetensorsFile;

/// The live bytes the safetensors reader may hold per byte of input: the
/// input and its data section copied once each, an `F16` tensor widened
/// to `f32` (2 × its bytes), BN-folded weights (about 1 ×), and the header's
/// JSON tree, whose worst case (`[0,0,0,…]`: a 32-byte value per 2 bytes,
/// in a vector that doubled) is 32 × the header.
pub const SAFETENSORS_ALLOC_RATIO: usize = 64;

/// A safetensors file of `header` (JSON) and `data`.
fn safetensors_bytes(header: &str, data: &[u8]) -> Vec<u8> {
    let mut v = (header.len() as u64).to_le_bytes().to_vec();
    v.extend_from_slice(header.as_bytes());
    v.extend_from_slice(data);
    v
}

impl Target for SafetensorsFile {
    fn name(&self) -> &'static str {
        "safetensors"
    }
    fn about(&self) -> &'static str {
        "network weights (depth::safetensors::Safetensors::parse, depth::net_weights::NetWeights)"
    }
    fn max_len(&self) -> usize {
        // The test fixture is 355 kB.
        1 << 20
    }
    fn alloc_bound(&self, len: usize) -> usize {
        (1 << 20) + SAFETENSORS_ALLOC_RATIO * len
    }
    fn dict(&self) -> &'static [&'static [u8]] {
        &[
            b"\"dtype\"",
            b"\"shape\"",
            b"\"data_offsets\"",
            b"\"__metadata__\"",
            b"\"F32\"",
            b"\"F16\"",
            b"\"BF16\"",
            b"\"U8\"",
            b"\"I64\"",
            b"\"BOOL\"",
            b"\"feature.conv1.conv.weight\"",
            b"[",
            b"]",
            b"{",
            b"}",
            b",",
            b":",
            b"0",
            b"-1",
            b"4294967296",
            b"18446744073709551615",
            b"18446744073709551616",
            b"1e400",
            b"null",
        ]
    }
    fn seeds(&self, _: Option<&Path>) -> anyhow::Result<Vec<Seed>> {
        let fixture = crate::crate_dir().join("../training/fixtures/nn_fixture.safetensors");
        let mut seeds = vec![(
            "nn_fixture.safetensors".into(),
            std::fs::read(&fixture).with_context(|| fixture.display().to_string())?,
        )];
        // What the project writes: two F32 tensors and metadata.
        let dir = scratch("safetensors");
        let path = dir.join("tiny.safetensors");
        let meta = std::collections::BTreeMap::from([("format".to_owned(), "tiny".to_owned())]);
        write_f32(
            &path,
            &[
                (
                    "a.weight".into(),
                    vec![2, 3],
                    &[1.0, -2.5, 3.25, 0.0, 7.0, -1e-3],
                ),
                ("a.bias".into(), vec![2], &[0.5, -0.5]),
            ],
            &meta,
        )?;
        seeds.push(("tiny.safetensors".into(), std::fs::read(&path)?));
        let _ = std::fs::remove_dir_all(&dir);
        // Every dtype the loader takes, and an empty tensor.
        let header = r#"{"h":{"dtype":"F16","shape":[2,2],"data_offsets":[0,8]},"u":{"dtype":"U8","shape":[3],"data_offsets":[8,11]},"e":{"dtype":"F32","shape":[0,4],"data_offsets":[11,11]},"f":{"dtype":"F32","shape":[1],"data_offsets":[11,15]}}"#;
        let mut data = Vec::new();
        for h in [0x3c00u16, 0xc000, 0x0001, 0x7bff] {
            data.extend_from_slice(&h.to_le_bytes());
        }
        data.extend_from_slice(&[7, 8, 9]);
        data.extend_from_slice(&1.5f32.to_le_bytes());
        seeds.push((
            "dtypes.safetensors".into(),
            safetensors_bytes(header, &data),
        ));
        Ok(seeds)
    }
    fn run(&mut self, input: &[u8]) {
        let Ok(file) = Safetensors::parse(input.to_vec()) else {
            return;
        };
        for (name, info) in file.tensors() {
            let entries = info.len();
            let range = info.range.len();
            match info.dtype.as_str() {
                "F32" | "F16" => {
                    let v = file
                        .f32s(name)
                        .unwrap_or_else(|e| panic!("`{name}` listed but not readable: {e}"));
                    assert_eq!(v.len(), entries, "`{name}`: entries of its shape");
                    let size = if info.dtype == "F32" { 4 } else { 2 };
                    assert_eq!(range, size * entries, "`{name}`: bytes of its shape");
                }
                "U8" => {
                    let v = file
                        .u8s(name)
                        .unwrap_or_else(|e| panic!("`{name}` listed but not readable: {e}"));
                    assert_eq!(v.len(), entries, "`{name}`: entries of its shape");
                }
                _ => assert!(matches!(
                    file.f32s(name),
                    Err(SafetensorsError::Dtype { .. })
                )),
            }
        }
        // The loader of the fixture's network (its inputs and stages are
        // not weights).
        if let Ok(w) = NetWeights::from_safetensors_ignoring(&file, &["input.", "stage."]) {
            assert!(w.channels > 0, "a network of 0 channels was accepted");
        }
    }
}
