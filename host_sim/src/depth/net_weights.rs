//! A depth network's weights: read from safetensors (the PyTorch
//! reference's export, `training/omnimvs/export.py`), checked against the
//! architecture ([`omnislam_core::nn::LAYERS`]) and with BN folded into the
//! convolutions; or random, for benchmarks and tests; or the weights
//! shipped in the binary ([`builtin`]: Tiny+ trained on the simulator's
//! scenes, provenance in `weights/PROVENANCE.md`).

use super::safetensors::{write_f32, Safetensors, SafetensorsError};
use omnislam_core::nn::architecture::{parameter_count, BN_EPS};
use omnislam_core::nn::{
    fold_batch_norm, BatchNorm, LayerKind, LayerSpec, NnError, OutputAxis, LAYERS,
};
use rand::{Rng, SeedableRng};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Tiny+'s shipped weights (`weights/tiny.safetensors`, the export of a
/// `training/train.py` checkpoint; how they were trained and what they
/// measure is in `weights/PROVENANCE.md` beside them).
pub const BUILTIN_TINY: &[u8] = include_bytes!("weights/tiny.safetensors");

/// The weights shipped for the network of channel width `ch`
/// (safetensors bytes), `None` where none are shipped (only Tiny+, `CH` = 4,
/// is).
pub fn builtin(ch: usize) -> Option<&'static [u8]> {
    (ch == 4).then_some(BUILTIN_TINY)
}

/// The shipped weights of channel width `ch` ([`builtin`]) as a file that
/// a [`crate::depth::net_depth::WeightsSource::File`] can name: written
/// once into `dir` as `<name>-builtin-<hash>.safetensors` (the hash, FNV-1a
/// of the bytes, names the weights in `depth.json`) and reused while its
/// bytes are the same. `None` where no weights are shipped for `ch`.
pub fn builtin_file(ch: usize, name: &str, dir: &Path) -> Result<Option<PathBuf>, WeightsError> {
    let Some(bytes) = builtin(ch) else {
        return Ok(None);
    };
    let hash = bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    });
    let path = dir.join(format!("{name}-builtin-{hash:016x}.safetensors"));
    let io = |source| {
        WeightsError::File(SafetensorsError::Io {
            path: path.display().to_string(),
            source,
        })
    };
    if std::fs::read(&path).ok().as_deref() != Some(bytes) {
        std::fs::create_dir_all(dir).map_err(io)?;
        // Written beside and renamed: a concurrent reader never sees half a file.
        let tmp = path.with_extension(format!("tmp{}", std::process::id()));
        std::fs::write(&tmp, bytes).map_err(io)?;
        std::fs::rename(&tmp, &path).map_err(io)?;
    }
    Ok(Some(path))
}

/// Why weights could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum WeightsError {
    /// The file could not be read or parsed.
    #[error(transparent)]
    File(#[from] SafetensorsError),
    /// The file's tensors do not form a network of the architecture.
    #[error("weights do not fit the architecture: {0}")]
    Architecture(String),
    /// A BN could not be folded (negative variance).
    #[error("folding BN of `{layer}`: {source}")]
    Fold {
        /// The layer.
        layer: &'static str,
        /// Why.
        source: NnError,
    },
}

/// One layer's BN-folded weights.
#[derive(Clone, Debug)]
pub struct FoldedLayer {
    /// The layer.
    pub spec: &'static LayerSpec,
    /// Weights in PyTorch's layout (conv `out × in × k…`, deconv
    /// `in × out × k…`), BN folded in.
    pub weight: Vec<f32>,
    /// Bias, BN folded in.
    pub bias: Vec<f32>,
}

/// A network's weights, every layer BN-folded.
#[derive(Clone, Debug)]
pub struct NetWeights {
    /// The channel width `CH`.
    pub channels: usize,
    /// Parameters of the source (conv weights and biases, BN scale and
    /// shift), counted from its tensors.
    pub parameters: usize,
    layers: BTreeMap<&'static str, FoldedLayer>,
}

/// The names of a layer's tensors: weight, bias, and BN's scale, shift,
/// running mean and running variance when it has BN.
pub fn tensor_names(spec: &LayerSpec) -> Vec<String> {
    let n = spec.name;
    if spec.batch_norm {
        [
            "conv.weight",
            "conv.bias",
            "bn.weight",
            "bn.bias",
            "bn.running_mean",
            "bn.running_var",
        ]
        .iter()
        .map(|t| format!("{n}.{t}"))
        .collect()
    } else {
        vec![format!("{n}.weight"), format!("{n}.bias")]
    }
}

/// The shape of each of a layer's tensors, in [`tensor_names`]' order.
pub fn tensor_shapes(spec: &LayerSpec, ch: usize) -> Vec<Vec<usize>> {
    let (w, rank) = spec.weight_shape(ch);
    let o = vec![spec.output.of(ch)];
    let mut v = vec![w[..rank].to_vec(), o.clone()];
    if spec.batch_norm {
        v.extend([o.clone(), o.clone(), o.clone(), o]);
    }
    v
}

/// Parameters held by the tensors of `file` (all but BN's running
/// statistics and names starting with one of `ignore`).
pub fn file_parameters(file: &Safetensors, ignore: &[&str]) -> usize {
    file.tensors()
        .iter()
        .filter(|(n, _)| !ignore.iter().any(|p| n.starts_with(p)))
        .filter(|(n, _)| !n.ends_with("running_mean") && !n.ends_with("running_var"))
        .map(|(_, t)| t.len())
        .sum()
}

impl NetWeights {
    /// Reads the weights at `path`.
    pub fn read(path: &Path) -> Result<Self, WeightsError> {
        Self::from_safetensors(&Safetensors::read(path)?)
    }

    /// The network in `file`: `CH` from the first layer's shape, every
    /// tensor of the architecture present with its shape, no other
    /// tensor but BN's `num_batches_tracked`.
    pub fn from_safetensors(file: &Safetensors) -> Result<Self, WeightsError> {
        Self::from_safetensors_ignoring(file, &[])
    }

    /// [`NetWeights::from_safetensors`] of a file that also holds other
    /// tensors, those whose names start with one of `ignore` (a fixture's
    /// inputs and outputs).
    pub fn from_safetensors_ignoring(
        file: &Safetensors,
        ignore: &[&str],
    ) -> Result<Self, WeightsError> {
        let arch = |m: String| WeightsError::Architecture(m);
        let first = file.info("feature.conv1.conv.weight")?;
        let ch = *first
            .shape
            .first()
            .ok_or_else(|| arch("feature.conv1.conv.weight has no shape".into()))?;
        let mut known = std::collections::BTreeSet::new();
        let mut layers = BTreeMap::new();
        for spec in &LAYERS {
            let names = tensor_names(spec);
            let shapes = tensor_shapes(spec, ch);
            let mut t = Vec::new();
            for (name, shape) in names.iter().zip(&shapes) {
                let info = file.info(name)?;
                if &info.shape != shape {
                    return Err(arch(format!(
                        "`{name}` is {:?}, CH = {ch} needs {shape:?}",
                        info.shape
                    )));
                }
                t.push(file.f32s(name)?);
                known.insert(name.clone());
            }
            layers.insert(spec.name, fold(spec, t)?);
        }
        if let Some(extra) = file
            .tensors()
            .keys()
            .filter(|n| !ignore.iter().any(|p| n.starts_with(p)))
            .find(|n| !known.contains(*n) && !n.ends_with("num_batches_tracked"))
        {
            return Err(arch(format!("unknown tensor `{extra}`")));
        }
        let parameters = file_parameters(file, ignore);
        if parameters != parameter_count(ch) {
            return Err(arch(format!(
                "{parameters} parameters, the architecture at CH = {ch} has {}",
                parameter_count(ch)
            )));
        }
        Ok(Self {
            channels: ch,
            parameters,
            layers,
        })
    }

    /// Random weights of channel width `ch` from `seed` (uniform, scaled
    /// by the fan-in; BN at identity statistics): for benchmarks and tests.
    pub fn random(ch: usize, seed: u64) -> Self {
        let layers = random_tensors(ch, seed)
            .into_iter()
            .map(|(spec, t)| fold(spec, t).map(|f| (spec.name, f)))
            .collect::<Result<_, _>>()
            .unwrap_or_default();
        Self {
            channels: ch,
            parameters: parameter_count(ch),
            layers,
        }
    }

    /// The folded layer `name` (one of [`LAYERS`]' names).
    pub fn layer(&self, name: &str) -> Result<&FoldedLayer, WeightsError> {
        self.layers
            .get(name)
            .ok_or_else(|| WeightsError::Architecture(format!("no layer `{name}`")))
    }
}

/// The unfolded tensors of random weights, per layer in
/// [`tensor_names`]' order.
fn random_tensors(ch: usize, seed: u64) -> Vec<(&'static LayerSpec, Vec<Vec<f32>>)> {
    let mut rng = rand::rngs::SmallRng::seed_from_u64(seed);
    LAYERS
        .iter()
        .map(|spec| {
            let fan_in = spec.input.of(ch) * spec.taps();
            let bound = (6.0 / fan_in as f32).sqrt();
            let shapes = tensor_shapes(spec, ch);
            let mut t: Vec<Vec<f32>> = Vec::new();
            let len = |i: usize| shapes[i].iter().product::<usize>();
            t.push(
                (0..len(0))
                    .map(|_| rng.random_range(-bound..bound))
                    .collect(),
            );
            t.push((0..len(1)).map(|_| rng.random_range(-0.1..0.1)).collect());
            if spec.batch_norm {
                let o = len(1);
                t.push((0..o).map(|_| rng.random_range(0.5..1.5)).collect());
                t.push((0..o).map(|_| rng.random_range(-0.2..0.2)).collect());
                t.push(vec![0.0; o]);
                t.push(vec![1.0; o]);
            }
            (spec, t)
        })
        .collect()
}

/// Writes random weights of channel width `ch` (see
/// [`NetWeights::random`]) to `path` in the export's format.
pub fn write_random(path: &Path, ch: usize, seed: u64) -> Result<(), WeightsError> {
    let tensors = random_tensors(ch, seed);
    let mut list = Vec::new();
    for (spec, t) in &tensors {
        for ((name, shape), data) in tensor_names(spec)
            .into_iter()
            .zip(tensor_shapes(spec, ch))
            .zip(t)
        {
            list.push((name, shape, data.as_slice()));
        }
    }
    let meta = BTreeMap::from([
        ("format".to_owned(), "omnislam-depth-net".to_owned()),
        ("channels".to_owned(), ch.to_string()),
        ("bn_eps".to_owned(), "1e-5".to_owned()),
    ]);
    Ok(write_f32(path, &list, &meta)?)
}

/// Folds a layer's BN (if any) into its weight and bias.
fn fold(spec: &'static LayerSpec, mut t: Vec<Vec<f32>>) -> Result<FoldedLayer, WeightsError> {
    if t.len() < 2 {
        return Err(WeightsError::Architecture(format!(
            "`{}` lacks tensors",
            spec.name
        )));
    }
    let rest = t.split_off(2);
    let (mut weight, mut bias) = (std::mem::take(&mut t[0]), std::mem::take(&mut t[1]));
    if spec.batch_norm {
        let [g, b, m, v] = rest.as_slice() else {
            return Err(WeightsError::Architecture(format!(
                "`{}` lacks its BN tensors",
                spec.name
            )));
        };
        let axis = match spec.kind {
            LayerKind::Deconv3d => OutputAxis::Second {
                in_channels: weight.len() / (bias.len() * spec.taps()).max(1),
            },
            _ => OutputAxis::First,
        };
        let bn = BatchNorm {
            weight: g,
            bias: b,
            running_mean: m,
            running_var: v,
            eps: BN_EPS,
        };
        fold_batch_norm(&mut weight, &mut bias, &bn, axis).map_err(|source| {
            WeightsError::Fold {
                layer: spec.name,
                source,
            }
        })?;
    }
    Ok(FoldedLayer { spec, weight, bias })
}

#[cfg(test)]
mod tests {
    use super::*;
    use omnislam_core::nn::NetworkSize;

    /// The shipped Tiny+ weights are a whole Tiny+ (`CH` = 4, the paper's
    /// 171,721 parameters) with BN statistics that fold (trained, not the
    /// identity statistics of fresh weights), written out as a file once
    /// and reused; no other size is shipped.
    #[test]
    fn the_shipped_tiny_weights_are_a_trained_tiny() {
        let file = Safetensors::parse(BUILTIN_TINY.to_vec()).unwrap();
        let w = NetWeights::from_safetensors(&file).unwrap();
        assert_eq!(w.channels, NetworkSize::Tiny.channels());
        assert_eq!(w.parameters, NetworkSize::Tiny.paper_parameters());
        let var = file.f32s("feature.conv1.bn.running_var").unwrap();
        assert!(var.iter().all(|v| v.is_finite() && *v > 0.0));
        assert!(var.iter().any(|v| (v - 1.0).abs() > 1e-3), "{var:?}");
        assert!(builtin(NetworkSize::Small.channels()).is_none());
        let dir = std::env::temp_dir().join(format!("omnislam-builtin-{}", std::process::id()));
        let a = builtin_file(4, "tiny", &dir).unwrap().unwrap();
        let b = builtin_file(4, "tiny", &dir).unwrap().unwrap();
        assert_eq!(a, b);
        assert_eq!(std::fs::read(&a).unwrap(), BUILTIN_TINY);
        assert!(NetWeights::read(&a).is_ok());
        assert!(builtin_file(8, "small", &dir).unwrap().is_none());
        std::fs::remove_dir_all(&dir).ok();
    }

    /// Random weights of each paper size, written and read back: the file's
    /// tensors hold the paper's parameter counts.
    #[test]
    fn files_of_the_three_sizes_hold_the_papers_parameter_counts() {
        let dir = std::env::temp_dir().join(format!("omnislam-netw-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for size in [NetworkSize::Tiny, NetworkSize::Small, NetworkSize::OmniMvs] {
            let path = dir.join(format!("{size:?}.safetensors"));
            write_random(&path, size.channels(), 7).unwrap();
            let file = Safetensors::read(&path).unwrap();
            assert_eq!(
                file_parameters(&file, &[]),
                size.paper_parameters(),
                "{size:?}"
            );
            let w = NetWeights::from_safetensors(&file).unwrap();
            assert_eq!(w.channels, size.channels());
            assert_eq!(w.parameters, size.paper_parameters());
            // Read back equals generated (BN at identity statistics folds
            // to the same numbers both ways).
            let r = NetWeights::random(size.channels(), 7);
            let (a, b) = (w.layer("cost.up.3").unwrap(), r.layer("cost.up.3").unwrap());
            assert_eq!(a.weight, b.weight);
            assert_eq!(a.bias, b.bias);
            std::fs::remove_file(&path).ok();
        }
        std::fs::remove_dir_all(&dir).ok();
    }
}
