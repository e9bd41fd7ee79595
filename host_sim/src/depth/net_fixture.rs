//! The parity fixture of the depth networks: a network with random
//! weights at a reduced size, its inputs and the PyTorch reference's output
//! of every stage (`training/make_fixture.py`, committed as
//! `training/fixtures/nn_fixture.safetensors`).
//!
//! The lookup tables are not stored but rebuilt here from the generator's
//! formula ([`fixture_tables`]), whose values are exact in `f32` (dyadic
//! constants), so both sides use the same bits.

use super::net_cpu::NetInput;
use super::net_weights::NetWeights;
use super::safetensors::Safetensors;
use super::CAMERAS;
use omnislam_core::sweep::VolumeDims;
use std::path::PathBuf;

/// The fixture file's path in the repository.
pub fn fixture_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("training")
        .join("fixtures")
        .join("nn_fixture.safetensors")
}

/// The fixture, read.
pub struct NetFixture {
    /// The whole file (stages under `stage.NAME`, strides in the metadata).
    pub file: Safetensors,
    /// The network's weights, BN folded.
    pub weights: NetWeights,
    /// Per camera: `grey / 255`, row-major.
    pub images: Vec<Vec<f32>>,
    /// Image columns.
    pub image_width: usize,
    /// Image rows.
    pub image_height: usize,
    /// Per camera: `N/2 × H × W × 2` tables.
    pub tables: Vec<Vec<f32>>,
    /// The output grid and hypotheses.
    pub output: VolumeDims,
}

fn meta_json(file: &Safetensors, key: &str) -> anyhow::Result<serde_json::Value> {
    let s = file
        .metadata()
        .get(key)
        .ok_or_else(|| anyhow::anyhow!("fixture metadata lacks `{key}`"))?;
    Ok(serde_json::from_str(s)?)
}

fn num(v: &serde_json::Value, key: &str) -> anyhow::Result<f64> {
    v[key]
        .as_f64()
        .ok_or_else(|| anyhow::anyhow!("fixture metadata lacks `{key}`"))
}

impl NetFixture {
    /// Reads the fixture at [`fixture_path`].
    pub fn read() -> anyhow::Result<Self> {
        let file = Safetensors::read(&fixture_path())?;
        let weights = NetWeights::from_safetensors_ignoring(&file, &["input.", "stage."])?;
        let grid = meta_json(&file, "grid")?;
        let image = meta_json(&file, "image")?;
        let output = VolumeDims::new(
            num(&grid, "width")? as usize,
            num(&grid, "height")? as usize,
            num(&grid, "count")? as usize,
        );
        let (iw, ih) = (
            num(&image, "width")? as usize,
            num(&image, "height")? as usize,
        );
        let grey = file.u8s("input.images")?;
        anyhow::ensure!(
            grey.len() == CAMERAS * iw * ih,
            "fixture images have the wrong size"
        );
        let images = grey
            .chunks_exact(iw * ih)
            .map(|g| g.iter().map(|&v| v as f32 / 255.0).collect())
            .collect();
        let t = meta_json(&file, "tables")?;
        let constants = [
            num(&t, "alpha")? as f32,
            num(&t, "beta")? as f32,
            num(&t, "gamma")? as f32,
            num(&t, "delta")? as f32,
        ];
        let tables = fixture_tables(output, iw, ih, constants);
        Ok(Self {
            file,
            weights,
            images,
            image_width: iw,
            image_height: ih,
            tables,
            output,
        })
    }

    /// The network input of the fixture.
    pub fn input(&self) -> NetInput<'_> {
        NetInput {
            images: core::array::from_fn(|k| self.images[k].as_slice()),
            image_width: self.image_width,
            image_height: self.image_height,
            tables: core::array::from_fn(|k| self.tables[k].as_slice()),
            output: self.output,
        }
    }

    /// The reference's samples of stage `name` and their stride in the
    /// stage's flattened output.
    pub fn stage(&self, name: &str) -> anyhow::Result<(Vec<f32>, usize)> {
        let v = self.file.f32s(&format!("stage.{name}"))?;
        let stride: usize = self
            .file
            .metadata()
            .get(&format!("stride.{name}"))
            .ok_or_else(|| anyhow::anyhow!("no stride of stage `{name}`"))?
            .parse()?;
        Ok((v, stride))
    }
}

/// The generator's tables (`fixture_tables` in `training/make_fixture.py`):
/// camera `k` looks at longitude offset `k·W/4`, sees the columns
/// `|s| < 3W/8` around it, `u = (Wi−1)/2 + s·α ± n·β`, `v = (Hi−1)/2 +
/// (y − (H−1)/2)·γ + n·δ·(k − 3/2)`; exact in `f32`.
pub fn fixture_tables(
    out: VolumeDims,
    iw: usize,
    ih: usize,
    [alpha, beta, gamma, delta]: [f32; 4],
) -> Vec<Vec<f32>> {
    let (w, h) = (out.width as i64, out.height);
    let spheres = out.count / 2;
    (0..CAMERAS)
        .map(|k| {
            let mut t = vec![f32::NAN; spheres * out.height * out.width * 2];
            let sign = if k % 2 == 0 { 1.0f64 } else { -1.0 };
            for n in 0..spheres {
                for y in 0..h {
                    for x in 0..out.width {
                        let s = (x as i64 - k as i64 * w / 4 + w / 2).rem_euclid(w) - w / 2;
                        if 8 * s.abs() >= 3 * w {
                            continue;
                        }
                        let u = ((iw - 1) as f64 / 2.0) as f32 + s as f32 * alpha;
                        let u = u + (n as f64 * beta as f64 * sign) as f32;
                        let v = ((ih - 1) as f64 / 2.0) as f32
                            + (y as f32 - ((h - 1) as f64 / 2.0) as f32) * gamma;
                        let v = v + (n as f64 * delta as f64 * (k as f64 - 1.5)) as f32;
                        let e = 2 * ((n * out.height + y) * out.width + x);
                        t[e] = u;
                        t[e + 1] = v;
                    }
                }
            }
            t
        })
        .collect()
}

/// `max |got − want| / max |want|` over the samples `want[i] =
/// reference[i·stride]` (the relative error of a stage at its own scale).
pub fn relative_error(got: &[f32], want: &[f32], stride: usize) -> f32 {
    let scale = want.iter().fold(0f32, |m, v| m.max(v.abs())).max(1e-12);
    let worst = want
        .iter()
        .enumerate()
        .map(|(i, &w)| got.get(i * stride).map_or(f32::INFINITY, |g| (g - w).abs()))
        .fold(
            0f32,
            |m, d| if d.is_nan() { f32::INFINITY } else { m.max(d) },
        );
    worst / scale
}

#[cfg(test)]
mod tests {
    use super::super::net_cpu::forward;
    use super::*;
    use std::collections::BTreeMap;

    /// The CPU forward pass equals the PyTorch reference within 1e-3
    /// (relative, at each stage's scale) at every stage and on the index
    /// and confidence maps.
    #[test]
    fn cpu_network_matches_the_pytorch_fixture() {
        if !fixture_path().is_file() {
            crate::samples::skip(
                "network fixture training/fixtures/nn_fixture.safetensors missing",
            );
            return;
        }
        let fx = NetFixture::read().unwrap();
        let mut got: BTreeMap<String, Vec<f32>> = BTreeMap::new();
        let out = forward(&fx.weights, &fx.input(), |name, v| {
            got.insert(name.to_owned(), v.to_vec());
        })
        .unwrap();
        let stages = fx
            .file
            .tensors()
            .keys()
            .filter_map(|k| k.strip_prefix("stage."))
            .map(str::to_owned)
            .collect::<Vec<_>>();
        assert_eq!(stages.len(), 20, "{stages:?}");
        for name in &stages {
            let (want, stride) = fx.stage(name).unwrap();
            let mine = got.get(name).unwrap_or_else(|| panic!("no stage {name}"));
            assert_eq!(
                mine.len().div_ceil(stride),
                want.len(),
                "{name}: sample count"
            );
            let e = relative_error(mine, &want, stride);
            eprintln!("stage {name:12} relative error {e:.2e}");
            assert!(e <= 1e-3, "stage {name}: relative error {e}");
        }
        // The index map spans the hypotheses (the fixture is not flat).
        let (lo, hi) = out
            .index
            .iter()
            .fold((f32::MAX, f32::MIN), |(a, b), &v| (a.min(v), b.max(v)));
        assert!(lo < 5.0 && hi > 25.0, "index range {lo}..{hi}");
    }
}
