//! Folding an inference-mode batch normalisation into the convolution
//! before it.
//!
//! BN maps a conv's output `y` of channel `o` to
//! `γₒ·(y − μₒ)/√(σ²ₒ + ε) + βₒ`; with `aₒ = γₒ/√(σ²ₒ + ε)` that is the
//! conv with weights `aₒ·w` (every weight feeding channel `o`) and bias
//! `aₒ·(b − μₒ) + βₒ`. Done once when the weights are loaded, so that no
//! layer at run time knows BN.

use super::error::{check_len, NnError};

/// The four per-channel tensors of an inference-mode BN and its epsilon.
#[derive(Clone, Copy, Debug)]
pub struct BatchNorm<'a> {
    /// Scale `γ`.
    pub weight: &'a [f32],
    /// Shift `β`.
    pub bias: &'a [f32],
    /// Running mean `μ`.
    pub running_mean: &'a [f32],
    /// Running variance `σ²` (`≥ 0`).
    pub running_var: &'a [f32],
    /// `ε` added to the variance (`> 0`; PyTorch's default `1e-5`).
    pub eps: f32,
}

/// Where a layer's weights keep the output channel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OutputAxis {
    /// `out × in × taps` (conv).
    First,
    /// `in × out × taps` (transposed conv); the value is `in`.
    Second {
        /// Input channels of the layer.
        in_channels: usize,
    },
}

/// Folds `bn` into the layer with `weight` and `bias` (`bias.len()` output
/// channels) in place.
pub fn fold_batch_norm(
    weight: &mut [f32],
    bias: &mut [f32],
    bn: &BatchNorm<'_>,
    axis: OutputAxis,
) -> Result<(), NnError> {
    let out = bias.len();
    for (what, t) in [
        ("bn weight", bn.weight),
        ("bn bias", bn.bias),
        ("bn running mean", bn.running_mean),
        ("bn running var", bn.running_var),
    ] {
        check_len(what, t.len(), out)?;
    }
    if !(bn.eps > 0.0 && bn.eps.is_finite()) {
        return Err(NnError::BadParameter { what: "bn eps" });
    }
    if bn.running_var.iter().any(|v| !(*v >= 0.0 && v.is_finite())) {
        return Err(NnError::BadParameter {
            what: "bn running var",
        });
    }
    let groups = match axis {
        OutputAxis::First => 1,
        OutputAxis::Second { in_channels } => in_channels,
    };
    if out == 0 || groups == 0 || weight.len() % (groups * out) != 0 {
        return Err(NnError::BadShape {
            what: "bn fold: weight length",
        });
    }
    let taps = weight.len() / (groups * out);
    for (o, b) in bias.iter_mut().enumerate() {
        let a = bn.weight[o] / libm::sqrtf(bn.running_var[o] + bn.eps);
        *b = a * (*b - bn.running_mean[o]) + bn.bias[o];
        for g in 0..groups {
            let start = (g * out + o) * taps;
            weight[start..start + taps].iter_mut().for_each(|w| *w *= a);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn folded_layer_equals_conv_then_bn() {
        // A 1×1 "conv": out = Σ_c w[o][c]·x[c] + b[o], 2 in, 3 out.
        let x = [0.7f32, -1.3];
        let w0 = [0.5f32, -0.25, 1.5, 0.75, -2.0, 0.125];
        let b0 = [0.1f32, -0.2, 0.3];
        let bn = BatchNorm {
            weight: &[1.2, 0.8, -0.5],
            bias: &[0.05, -0.1, 0.2],
            running_mean: &[0.3, -0.4, 0.0],
            running_var: &[0.5, 2.0, 0.0],
            eps: 1e-5,
        };
        let conv = |w: &[f32], b: &[f32], o: usize| w[2 * o] * x[0] + w[2 * o + 1] * x[1] + b[o];
        let (mut w, mut b) = (w0, b0);
        fold_batch_norm(&mut w, &mut b, &bn, OutputAxis::First).unwrap();
        for o in 0..3 {
            let y = conv(&w0, &b0, o);
            let want = bn.weight[o] * (y - bn.running_mean[o])
                / libm::sqrtf(bn.running_var[o] + bn.eps)
                + bn.bias[o];
            assert!((conv(&w, &b, o) - want).abs() < 1e-4, "channel {o}");
        }
        // Transposed layout: `in × out`; the same weights transposed.
        let mut wt = [w0[0], w0[2], w0[4], w0[1], w0[3], w0[5]];
        let mut bt = b0;
        fold_batch_norm(&mut wt, &mut bt, &bn, OutputAxis::Second { in_channels: 2 }).unwrap();
        for o in 0..3 {
            assert!((wt[o] - w[2 * o]).abs() < 1e-6 && (wt[3 + o] - w[2 * o + 1]).abs() < 1e-6);
            assert_eq!(bt[o], b[o]);
        }
        let bad = BatchNorm {
            running_var: &[1.0, -1.0, 1.0],
            ..bn
        };
        assert!(fold_batch_norm(&mut w, &mut b, &bad, OutputAxis::First).is_err());
    }
}
