//! What a layer does to its output after the convolution and bias: nothing,
//! a ReLU, or a residual (or skip) added before the ReLU.

use super::error::{check_len, NnError};

/// The step after a convolution's sum and bias (BN already folded in).
#[derive(Clone, Copy, Debug)]
pub enum Epilogue<'a> {
    /// The output as it is (the "+" feature conv, the transfer conv, the
    /// last deconv).
    Identity,
    /// `max(0, ·)`.
    Relu,
    /// `max(0, · + r)` with `r` the entry at the same position of the given
    /// tensor, the layer's whole output shape (a residual block's input, a
    /// decoder level's skip).
    AddRelu(&'a [f32]),
}

impl Epilogue<'_> {
    /// `Err` unless a residual holds `len` entries (the whole output).
    pub(crate) fn check(&self, len: usize) -> Result<(), NnError> {
        match self {
            Self::AddRelu(r) => check_len("residual", r.len(), len),
            _ => Ok(()),
        }
    }

    /// Applies the step to `out`, which sits at entry `offset` of the
    /// layer's whole output.
    #[inline]
    pub(crate) fn apply(&self, out: &mut [f32], offset: usize) {
        match self {
            Self::Identity => {}
            Self::Relu => out.iter_mut().for_each(|v| *v = v.max(0.0)),
            Self::AddRelu(r) => {
                let n = out.len();
                out.iter_mut()
                    .zip(&r[offset..offset + n])
                    .for_each(|(v, &a)| *v = (*v + a).max(0.0));
            }
        }
    }
}
