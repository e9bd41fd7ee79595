//! Colourised outputs: the inverse-depth index map through the turbo
//! colour map (near = red, far = blue) and the confidence as grey.

use super::DepthMap;
use std::path::Path;

/// Google's turbo colour map at `t ∈ [0, 1]` (polynomial approximation), RGB.
pub fn turbo(t: f32) -> [u8; 3] {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let r = 0.135_721_38
        + t * (4.615_392_6
            + t * (-42.660_324 + t * (132.131_08 + t * (-152.948_24 + t * 59.286_38))));
    let g = 0.091_402_61
        + t * (2.194_188_4
            + t * (4.842_966_6 + t * (-14.185_034 + t * (4.277_298_6 + t * 2.829_566))));
    let b = 0.106_673_3
        + t * (12.641_946 + t * (-60.582_05 + t * (110.362_77 + t * (-89.903_11 + t * 27.348_25))));
    let c = |v: f32| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    [c(r), c(g), c(b)]
}

/// RGB pixels (row-major) of the index map, index `0` blue … `N−1` red.
pub fn colourise_index(index: &[f32], count: usize) -> Vec<u8> {
    let scale = 1.0 / (count.max(2) - 1) as f32;
    index.iter().flat_map(|&i| turbo(i * scale)).collect()
}

/// Writes `index` colourised to `path` (PNG).
pub fn write_index_png(path: &Path, map: &DepthMap, count: usize) -> anyhow::Result<()> {
    let rgb = colourise_index(&map.index, count);
    image::save_buffer(
        path,
        &rgb,
        map.width as u32,
        map.height as u32,
        image::ExtendedColorType::Rgb8,
    )?;
    Ok(())
}

/// Writes the confidence (0 black … 1 white) to `path` (PNG).
pub fn write_confidence_png(path: &Path, map: &DepthMap) -> anyhow::Result<()> {
    let grey: Vec<u8> = map
        .confidence
        .iter()
        .map(|&c| (c.clamp(0.0, 1.0) * 255.0).round() as u8)
        .collect();
    image::save_buffer(
        path,
        &grey,
        map.width as u32,
        map.height as u32,
        image::ExtendedColorType::L8,
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn turbo_ends() {
        // Turbo starts dark (its polynomial is slightly red at exactly 0),
        // turns blue quickly and ends dark red.
        let lo = turbo(0.0);
        assert!(lo.iter().all(|&c| c < 60), "far end is dark: {lo:?}");
        let far = turbo(0.1);
        let near = turbo(0.9);
        assert!(far[2] > far[0] && far[2] > far[1], "far is blue: {far:?}");
        assert!(
            near[0] > near[2] && near[0] > near[1],
            "near is red: {near:?}"
        );
        assert_eq!(turbo(f32::NAN), turbo(0.0));
        assert_eq!(turbo(-3.0), turbo(0.0));
        assert_eq!(turbo(7.0), turbo(1.0));
        assert_eq!(colourise_index(&[0.0, 9.0], 10).len(), 6);
    }
}
