//! The networks' architecture: every layer with its name, kind and
//! widths, from which the weights' names and shapes, the parameter counts
//! and the order of the forward pass follow.
//!
//! The names are the PyTorch reference's `state_dict` names
//! (`training/omnimvs/model.py`): a layer with BN holds
//! `NAME.conv.weight`, `NAME.conv.bias`, `NAME.bn.weight`, `NAME.bn.bias`,
//! `NAME.bn.running_mean`, `NAME.bn.running_var`; one without holds
//! `NAME.weight`, `NAME.bias`. Widths are multiples of the size's channel
//! width `CH` ([`NetworkSize::channels`]).
//!
//! Forward pass (every conv but the marked ones is followed by BN and
//! ReLU; BN folds into the conv at load time, [`super::batch_norm`]):
//!
//! | stage | layers | out |
//! |---|---|---|
//! | features | `feature.conv1` (5×5 s2), `feature.res.{0..4}.conv_{a,b}`, `feature.dilated.{0..2}.conv_{a,b}` (d 2, 3, 4), `feature.last` (no BN/ReLU) | `CH × Hi/2 × Wi/2` |
//! | sweep | [`super::feature_sweep`] per sphere, `transfer` (3×3 s2, no BN/ReLU), cameras concatenated | `4CH × N/2 × H/2 × W/2` |
//! | cost | `cost.fusion`, `cost.conv1` (level 1), `cost.down.{0..3}` (s2, levels 2–5), `cost.branch.{0..4}.conv_{a,b}` (skips) | `8CH × N/32 × H/32 × W/32` |
//! | decoder | `cost.up.{0..3}` (deconv, skip of levels 4…1 added before the ReLU), `cost.last` (deconv, no BN/ReLU) | `1 × N × H × W` |
//! | regression | [`crate::sweep::regression`] with [`REGRESSION`] | `H × W` |

use super::error::NnError;
use crate::sweep::RegressionParams;

/// BN's epsilon (PyTorch's default, the reference's).
pub const BN_EPS: f32 = 1e-5;

/// The regression of the cost (`softmax(−cost)` over the hypotheses and
/// the expected index): the classical path's stage at temperature 1 over
/// all hypotheses.
pub const REGRESSION: RegressionParams = RegressionParams {
    temperature: 1.0,
    window: 0,
};

/// The grid width, height and hypothesis count must be multiples of this
/// (four stride-2 levels below the half-resolution volume).
pub const SIZE_MULTIPLE: usize = 32;

/// The three sizes of the paper.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum NetworkSize {
    /// OmniMVS+, `CH` = 32 (10.91 M parameters).
    OmniMvs,
    /// Small+, `CH` = 8 (0.68 M).
    Small,
    /// Tiny+, `CH` = 4 (0.17 M).
    Tiny,
}

impl NetworkSize {
    /// The channel width `CH`.
    pub const fn channels(self) -> usize {
        match self {
            Self::OmniMvs => 32,
            Self::Small => 8,
            Self::Tiny => 4,
        }
    }

    /// The paper's parameter count of the size (conv weights and biases,
    /// BN scale and shift), what [`parameter_count`] gives.
    pub const fn paper_parameters(self) -> usize {
        match self {
            Self::OmniMvs => 10_905_409,
            Self::Small => 683_857,
            Self::Tiny => 171_721,
        }
    }
}

/// What a layer computes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LayerKind {
    /// [`super::Conv2d`] with zero padding `dilation·⌊kernel/2⌋`.
    Conv2d {
        /// Square kernel size.
        kernel: usize,
        /// Stride.
        stride: usize,
        /// Dilation.
        dilation: usize,
    },
    /// [`super::Conv3d`], kernel 3, padding 1.
    Conv3d {
        /// Stride (2 at the start of encoder levels 2–5).
        stride: usize,
    },
    /// [`super::Deconv3d`], kernel 3, stride 2, padding 1, output padding 1.
    Deconv3d,
}

/// A channel count: one, or a multiple of `CH`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Width {
    /// One channel (the grey image, the cost).
    One,
    /// `m·CH` channels.
    Ch(usize),
}

impl Width {
    /// The count for channel width `ch`.
    pub const fn of(self, ch: usize) -> usize {
        match self {
            Self::One => 1,
            Self::Ch(m) => m * ch,
        }
    }
}

/// One layer of the architecture.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LayerSpec {
    /// The reference's module name (the prefix of its tensors' names).
    pub name: &'static str,
    /// What it computes.
    pub kind: LayerKind,
    /// Input channels.
    pub input: Width,
    /// Output channels.
    pub output: Width,
    /// Whether a BN follows (folded at load time).
    pub batch_norm: bool,
}

impl LayerSpec {
    /// Kernel taps (`k²` or `k³`).
    pub const fn taps(&self) -> usize {
        match self.kind {
            LayerKind::Conv2d { kernel, .. } => kernel * kernel,
            LayerKind::Conv3d { .. } | LayerKind::Deconv3d => 27,
        }
    }

    /// Zero padding on every side.
    pub const fn padding(&self) -> usize {
        match self.kind {
            LayerKind::Conv2d {
                kernel, dilation, ..
            } => dilation * (kernel / 2),
            LayerKind::Conv3d { .. } | LayerKind::Deconv3d => 1,
        }
    }

    /// The weight tensor's shape in PyTorch's layout (conv `out × in × k…`,
    /// deconv `in × out × k…`); the first `rank` entries count.
    pub const fn weight_shape(&self, ch: usize) -> ([usize; 5], usize) {
        let (i, o) = (self.input.of(ch), self.output.of(ch));
        match self.kind {
            LayerKind::Conv2d { kernel: k, .. } => ([o, i, k, k, 0], 4),
            LayerKind::Conv3d { .. } => ([o, i, 3, 3, 3], 5),
            LayerKind::Deconv3d => ([i, o, 3, 3, 3], 5),
        }
    }

    /// Weight entries, `in·out·taps`.
    pub const fn weight_len(&self, ch: usize) -> usize {
        self.input.of(ch) * self.output.of(ch) * self.taps()
    }

    /// Parameters: weights, bias, and BN's scale and shift when present.
    pub const fn parameters(&self, ch: usize) -> usize {
        let o = self.output.of(ch);
        self.weight_len(ch) + o + if self.batch_norm { 2 * o } else { 0 }
    }
}

/// The layer called `name`, if the architecture has one.
pub fn layer(name: &str) -> Option<&'static LayerSpec> {
    LAYERS.iter().find(|l| l.name == name)
}

/// Parameters of the network with channel width `ch` (conv weights and
/// biases, BN scale and shift; BN's running statistics are not
/// parameters).
pub const fn parameter_count(ch: usize) -> usize {
    let mut n = 0;
    let mut i = 0;
    while i < LAYERS.len() {
        n += LAYERS[i].parameters(ch);
        i += 1;
    }
    n
}

/// `Err` unless the grid `width × height` and the hypothesis count are
/// positive multiples of [`SIZE_MULTIPLE`].
pub fn check_grid(width: usize, height: usize, count: usize) -> Result<(), NnError> {
    let ok = |n: usize| n > 0 && n % SIZE_MULTIPLE == 0;
    if ok(width) && ok(height) && ok(count) {
        Ok(())
    } else {
        Err(NnError::BadShape {
            what: "grid width, height and hypotheses must be multiples of 32",
        })
    }
}

/// Every layer, in the order of the forward pass.
pub const LAYERS: [LayerSpec; 40] = [
    LayerSpec {
        name: "feature.conv1",
        kind: LayerKind::Conv2d {
            kernel: 5,
            stride: 2,
            dilation: 1,
        },
        input: Width::One,
        output: Width::Ch(1),
        batch_norm: true,
    },
    LayerSpec {
        name: "feature.res.0.conv_a",
        kind: LayerKind::Conv2d {
            kernel: 3,
            stride: 1,
            dilation: 1,
        },
        input: Width::Ch(1),
        output: Width::Ch(1),
        batch_norm: true,
    },
    LayerSpec {
        name: "feature.res.0.conv_b",
        kind: LayerKind::Conv2d {
            kernel: 3,
            stride: 1,
            dilation: 1,
        },
        input: Width::Ch(1),
        output: Width::Ch(1),
        batch_norm: true,
    },
    LayerSpec {
        name: "feature.res.1.conv_a",
        kind: LayerKind::Conv2d {
            kernel: 3,
            stride: 1,
            dilation: 1,
        },
        input: Width::Ch(1),
        output: Width::Ch(1),
        batch_norm: true,
    },
    LayerSpec {
        name: "feature.res.1.conv_b",
        kind: LayerKind::Conv2d {
            kernel: 3,
            stride: 1,
            dilation: 1,
        },
        input: Width::Ch(1),
        output: Width::Ch(1),
        batch_norm: true,
    },
    LayerSpec {
        name: "feature.res.2.conv_a",
        kind: LayerKind::Conv2d {
            kernel: 3,
            stride: 1,
            dilation: 1,
        },
        input: Width::Ch(1),
        output: Width::Ch(1),
        batch_norm: true,
    },
    LayerSpec {
        name: "feature.res.2.conv_b",
        kind: LayerKind::Conv2d {
            kernel: 3,
            stride: 1,
            dilation: 1,
        },
        input: Width::Ch(1),
        output: Width::Ch(1),
        batch_norm: true,
    },
    LayerSpec {
        name: "feature.res.3.conv_a",
        kind: LayerKind::Conv2d {
            kernel: 3,
            stride: 1,
            dilation: 1,
        },
        input: Width::Ch(1),
        output: Width::Ch(1),
        batch_norm: true,
    },
    LayerSpec {
        name: "feature.res.3.conv_b",
        kind: LayerKind::Conv2d {
            kernel: 3,
            stride: 1,
            dilation: 1,
        },
        input: Width::Ch(1),
        output: Width::Ch(1),
        batch_norm: true,
    },
    LayerSpec {
        name: "feature.res.4.conv_a",
        kind: LayerKind::Conv2d {
            kernel: 3,
            stride: 1,
            dilation: 1,
        },
        input: Width::Ch(1),
        output: Width::Ch(1),
        batch_norm: true,
    },
    LayerSpec {
        name: "feature.res.4.conv_b",
        kind: LayerKind::Conv2d {
            kernel: 3,
            stride: 1,
            dilation: 1,
        },
        input: Width::Ch(1),
        output: Width::Ch(1),
        batch_norm: true,
    },
    LayerSpec {
        name: "feature.dilated.0.conv_a",
        kind: LayerKind::Conv2d {
            kernel: 3,
            stride: 1,
            dilation: 2,
        },
        input: Width::Ch(1),
        output: Width::Ch(1),
        batch_norm: true,
    },
    LayerSpec {
        name: "feature.dilated.0.conv_b",
        kind: LayerKind::Conv2d {
            kernel: 3,
            stride: 1,
            dilation: 2,
        },
        input: Width::Ch(1),
        output: Width::Ch(1),
        batch_norm: true,
    },
    LayerSpec {
        name: "feature.dilated.1.conv_a",
        kind: LayerKind::Conv2d {
            kernel: 3,
            stride: 1,
            dilation: 3,
        },
        input: Width::Ch(1),
        output: Width::Ch(1),
        batch_norm: true,
    },
    LayerSpec {
        name: "feature.dilated.1.conv_b",
        kind: LayerKind::Conv2d {
            kernel: 3,
            stride: 1,
            dilation: 3,
        },
        input: Width::Ch(1),
        output: Width::Ch(1),
        batch_norm: true,
    },
    LayerSpec {
        name: "feature.dilated.2.conv_a",
        kind: LayerKind::Conv2d {
            kernel: 3,
            stride: 1,
            dilation: 4,
        },
        input: Width::Ch(1),
        output: Width::Ch(1),
        batch_norm: true,
    },
    LayerSpec {
        name: "feature.dilated.2.conv_b",
        kind: LayerKind::Conv2d {
            kernel: 3,
            stride: 1,
            dilation: 4,
        },
        input: Width::Ch(1),
        output: Width::Ch(1),
        batch_norm: true,
    },
    LayerSpec {
        name: "feature.last",
        kind: LayerKind::Conv2d {
            kernel: 3,
            stride: 1,
            dilation: 1,
        },
        input: Width::Ch(1),
        output: Width::Ch(1),
        batch_norm: false,
    },
    LayerSpec {
        name: "transfer",
        kind: LayerKind::Conv2d {
            kernel: 3,
            stride: 2,
            dilation: 1,
        },
        input: Width::Ch(1),
        output: Width::Ch(1),
        batch_norm: false,
    },
    LayerSpec {
        name: "cost.fusion",
        kind: LayerKind::Conv3d { stride: 1 },
        input: Width::Ch(4),
        output: Width::Ch(2),
        batch_norm: true,
    },
    LayerSpec {
        name: "cost.conv1",
        kind: LayerKind::Conv3d { stride: 1 },
        input: Width::Ch(2),
        output: Width::Ch(2),
        batch_norm: true,
    },
    LayerSpec {
        name: "cost.down.0",
        kind: LayerKind::Conv3d { stride: 2 },
        input: Width::Ch(2),
        output: Width::Ch(4),
        batch_norm: true,
    },
    LayerSpec {
        name: "cost.down.1",
        kind: LayerKind::Conv3d { stride: 2 },
        input: Width::Ch(4),
        output: Width::Ch(4),
        batch_norm: true,
    },
    LayerSpec {
        name: "cost.down.2",
        kind: LayerKind::Conv3d { stride: 2 },
        input: Width::Ch(4),
        output: Width::Ch(4),
        batch_norm: true,
    },
    LayerSpec {
        name: "cost.down.3",
        kind: LayerKind::Conv3d { stride: 2 },
        input: Width::Ch(4),
        output: Width::Ch(8),
        batch_norm: true,
    },
    LayerSpec {
        name: "cost.branch.0.conv_a",
        kind: LayerKind::Conv3d { stride: 1 },
        input: Width::Ch(2),
        output: Width::Ch(2),
        batch_norm: true,
    },
    LayerSpec {
        name: "cost.branch.0.conv_b",
        kind: LayerKind::Conv3d { stride: 1 },
        input: Width::Ch(2),
        output: Width::Ch(2),
        batch_norm: true,
    },
    LayerSpec {
        name: "cost.branch.1.conv_a",
        kind: LayerKind::Conv3d { stride: 1 },
        input: Width::Ch(4),
        output: Width::Ch(4),
        batch_norm: true,
    },
    LayerSpec {
        name: "cost.branch.1.conv_b",
        kind: LayerKind::Conv3d { stride: 1 },
        input: Width::Ch(4),
        output: Width::Ch(4),
        batch_norm: true,
    },
    LayerSpec {
        name: "cost.branch.2.conv_a",
        kind: LayerKind::Conv3d { stride: 1 },
        input: Width::Ch(4),
        output: Width::Ch(4),
        batch_norm: true,
    },
    LayerSpec {
        name: "cost.branch.2.conv_b",
        kind: LayerKind::Conv3d { stride: 1 },
        input: Width::Ch(4),
        output: Width::Ch(4),
        batch_norm: true,
    },
    LayerSpec {
        name: "cost.branch.3.conv_a",
        kind: LayerKind::Conv3d { stride: 1 },
        input: Width::Ch(4),
        output: Width::Ch(4),
        batch_norm: true,
    },
    LayerSpec {
        name: "cost.branch.3.conv_b",
        kind: LayerKind::Conv3d { stride: 1 },
        input: Width::Ch(4),
        output: Width::Ch(4),
        batch_norm: true,
    },
    LayerSpec {
        name: "cost.branch.4.conv_a",
        kind: LayerKind::Conv3d { stride: 1 },
        input: Width::Ch(8),
        output: Width::Ch(8),
        batch_norm: true,
    },
    LayerSpec {
        name: "cost.branch.4.conv_b",
        kind: LayerKind::Conv3d { stride: 1 },
        input: Width::Ch(8),
        output: Width::Ch(8),
        batch_norm: true,
    },
    LayerSpec {
        name: "cost.up.0",
        kind: LayerKind::Deconv3d,
        input: Width::Ch(8),
        output: Width::Ch(4),
        batch_norm: true,
    },
    LayerSpec {
        name: "cost.up.1",
        kind: LayerKind::Deconv3d,
        input: Width::Ch(4),
        output: Width::Ch(4),
        batch_norm: true,
    },
    LayerSpec {
        name: "cost.up.2",
        kind: LayerKind::Deconv3d,
        input: Width::Ch(4),
        output: Width::Ch(4),
        batch_norm: true,
    },
    LayerSpec {
        name: "cost.up.3",
        kind: LayerKind::Deconv3d,
        input: Width::Ch(4),
        output: Width::Ch(2),
        batch_norm: true,
    },
    LayerSpec {
        name: "cost.last",
        kind: LayerKind::Deconv3d,
        input: Width::Ch(2),
        output: Width::One,
        batch_norm: false,
    },
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameter_counts_are_the_papers() {
        for size in [NetworkSize::OmniMvs, NetworkSize::Small, NetworkSize::Tiny] {
            assert_eq!(parameter_count(size.channels()), size.paper_parameters());
        }
        // And the PyTorch reference's count at the fixture's CH = 2.
        assert_eq!(parameter_count(2), 43_309);
    }

    #[test]
    fn names_are_unique_and_found() {
        for (i, l) in LAYERS.iter().enumerate() {
            assert!(LAYERS[..i].iter().all(|m| m.name != l.name), "{}", l.name);
            assert_eq!(layer(l.name), Some(l));
        }
        assert_eq!(layer("cost.up.4"), None);
    }

    #[test]
    fn grids_must_be_multiples_of_32() {
        assert!(check_grid(640, 160, 192).is_ok());
        assert!(check_grid(640, 150, 192).is_err());
        assert!(check_grid(0, 32, 32).is_err());
    }
}
