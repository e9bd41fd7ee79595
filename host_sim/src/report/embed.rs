//! Embedding images in the page: PNG encoding of grey and RGB pixels,
//! base64 and `data:` URIs, and the box-filter downscale that keeps the
//! fisheye images small.

use crate::dataset::GreyImage;
use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ExtendedColorType, ImageEncoder};

/// The standard base64 alphabet (RFC 4648 §4).
const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

/// `bytes` in standard base64 with `=` padding (RFC 4648 §4), no line
/// breaks: what a `data:` URI carries.
pub fn base64(bytes: &[u8]) -> String {
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            chunk.get(1).copied().unwrap_or(0),
            chunk.get(2).copied().unwrap_or(0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        let sextet = |i: u32| char::from(ALPHABET[((n >> (18 - 6 * i)) & 63) as usize]);
        out.push(sextet(0));
        out.push(sextet(1));
        out.push(if chunk.len() > 1 { sextet(2) } else { '=' });
        out.push(if chunk.len() > 2 { sextet(3) } else { '=' });
    }
    out
}

/// A `data:` URI of `bytes` of the MIME type `mime` (e.g. `image/png`).
pub fn data_uri(mime: &str, bytes: &[u8]) -> String {
    format!("data:{mime};base64,{}", base64(bytes))
}

/// The PNG of `width × height` pixels `pixels` of `colour` (`L8` grey or
/// `Rgb8`), at the default compression level (the best level makes the
/// example report 0.6 % smaller and its mesh preview 4× slower to encode:
/// `docs/report.md`).
pub fn encode_png(
    pixels: &[u8],
    width: usize,
    height: usize,
    colour: ExtendedColorType,
) -> anyhow::Result<Vec<u8>> {
    let mut png = Vec::new();
    PngEncoder::new_with_quality(&mut png, CompressionType::Default, FilterType::Adaptive)
        .write_image(pixels, width as u32, height as u32, colour)?;
    Ok(png)
}

/// `image` shrunk to at most `max_width` columns, the aspect kept (rows
/// rounded, at least 1), each output pixel the mean of the input pixels its
/// footprint covers (a box filter: no aliasing of the fisheye's fine
/// texture). An image already narrow enough is returned as it is.
pub fn downscale_grey(image: &GreyImage, max_width: usize) -> GreyImage {
    let max_width = max_width.max(1);
    if image.width <= max_width || image.height == 0 {
        return image.clone();
    }
    let (w, h) = (image.width, image.height);
    let out_w = max_width;
    let out_h = ((h * out_w + w / 2) / w).max(1);
    // Input columns [x0, x1) of output column i (every input column in
    // exactly one output column), likewise rows.
    let span = |i: usize, out: usize, len: usize| {
        (i * len / out, ((i + 1) * len / out).max(i * len / out + 1))
    };
    let mut data = Vec::with_capacity(out_w * out_h);
    for oy in 0..out_h {
        let (y0, y1) = span(oy, out_h, h);
        for ox in 0..out_w {
            let (x0, x1) = span(ox, out_w, w);
            let mut sum = 0u64;
            for y in y0..y1 {
                let row = &image.data[y * w..y * w + w];
                sum += row[x0..x1].iter().map(|&v| u64::from(v)).sum::<u64>();
            }
            let n = ((y1 - y0) * (x1 - x0)) as u64;
            data.push(((sum + n / 2) / n) as u8);
        }
    }
    GreyImage {
        width: out_w,
        height: out_h,
        data,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A plain decoder, for the round trip only.
    fn decode(text: &str) -> Vec<u8> {
        let value = |c: u8| ALPHABET.iter().position(|&a| a == c).unwrap() as u32;
        let mut out = Vec::new();
        for quad in text.as_bytes().chunks(4) {
            let pad = quad.iter().filter(|&&c| c == b'=').count();
            let n = quad
                .iter()
                .map(|&c| if c == b'=' { 0 } else { value(c) })
                .fold(0u32, |n, v| (n << 6) | v);
            let bytes = [(n >> 16) as u8, (n >> 8) as u8, n as u8];
            out.extend_from_slice(&bytes[..3 - pad]);
        }
        out
    }

    #[test]
    fn base64_matches_rfc4648_vectors() {
        // RFC 4648 §10.
        let vectors = [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ];
        for (plain, coded) in vectors {
            assert_eq!(base64(plain.as_bytes()), coded, "{plain:?}");
        }
        assert_eq!(data_uri("image/png", b"foo"), "data:image/png;base64,Zm9v");
    }

    #[test]
    fn base64_round_trips_every_byte_and_length() {
        let bytes: Vec<u8> = (0..=255u8).chain((0..=255u8).rev()).collect();
        for len in 0..bytes.len() {
            let coded = base64(&bytes[..len]);
            assert_eq!(coded.len(), len.div_ceil(3) * 4);
            assert_eq!(decode(&coded), &bytes[..len], "length {len}");
        }
    }

    #[test]
    fn downscale_averages_boxes_and_keeps_aspect() {
        // 4×2 → 2×1: each output pixel the mean of a 2×2 box.
        let image = GreyImage {
            width: 4,
            height: 2,
            data: vec![0, 10, 100, 100, 20, 30, 200, 0],
        };
        let small = downscale_grey(&image, 2);
        assert_eq!((small.width, small.height), (2, 1));
        assert_eq!(small.data, vec![15, 100]);
        // Narrow enough already: unchanged.
        assert_eq!(downscale_grey(&image, 4), image);
        // 800×768 → 200×192.
        let big = GreyImage {
            width: 800,
            height: 768,
            data: vec![77; 800 * 768],
        };
        let small = downscale_grey(&big, 200);
        assert_eq!((small.width, small.height), (200, 192));
        assert!(small.data.iter().all(|&v| v == 77));
    }

    #[test]
    fn png_decodes_to_its_pixels() {
        let pixels = [1u8, 2, 3, 4, 5, 6];
        let png = encode_png(&pixels, 2, 1, ExtendedColorType::Rgb8).unwrap();
        let back = image::load_from_memory(&png).unwrap().to_rgb8();
        assert_eq!((back.width(), back.height()), (2, 1));
        assert_eq!(back.as_raw().as_slice(), &pixels);
    }
}
