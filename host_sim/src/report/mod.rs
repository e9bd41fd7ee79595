//! The self-contained HTML report of a run (`report.html`): one file that
//! opens offline in any browser, every image embedded as a `data:` URI, no
//! network, no script libraries (a few lines of inline script only check
//! that the page loaded).
//!
//! It shows, from a [`ReportData`] the run driver fills:
//!
//! * the title, the dataset and the run's settings;
//! * the top view of the trajectory (the paper's Fig. 1,
//!   [`svg_trajectory`]): the estimate coloured by height beside the
//!   ground truth, keyframes, start and end, a metre grid;
//! * a few frame sets' fisheye images (shrunk to [`FISHEYE_WIDTH`]
//!   columns) beside their colourised depth maps;
//! * a preview of the fused mesh rendered on the CPU ([`mesh_preview`]);
//! * metric tables, or "no ground truth: no metrics";
//! * time per stage with bars, and the tracking states ([`timing`]).
//!
//! [`render_report`] builds the page as a string, [`write_report`] writes
//! it. `docs/report.md` says how to look at it and check it in a browser.

pub mod data;
pub mod embed;
pub mod html;
pub mod mesh_preview;
pub mod svg_trajectory;
pub mod timing;

pub use data::{
    tracking_state_from_name, DepthImage, DepthPreview, MetricRow, MetricSection, MetricValue,
    ReportData, ReportPose, TrackingState,
};
pub use mesh_preview::{render_mesh, render_mesh_with_path, MeshImage, MeshView};

use anyhow::Context;
use std::path::Path;

/// Columns the fisheye images are shrunk to in the depth previews (4 of
/// them at 200 columns keep a preview around 100 kB).
pub const FISHEYE_WIDTH: usize = 200;
/// Widest depth map embedded as it is; wider ones are shrunk to this.
pub const DEPTH_MAX_WIDTH: usize = 800;

/// The page of `data` (a complete HTML document). Never fails: an image
/// that cannot be embedded (a corrupt PNG, pixels that do not match their
/// size) is replaced by a note saying why.
pub fn render_report(data: &ReportData) -> String {
    html::page(data)
}

/// Writes the page of `data` to `path` (see [`render_report`]); fails only
/// when the file cannot be written, naming it.
pub fn write_report(path: &Path, data: &ReportData) -> anyhow::Result<()> {
    std::fs::write(path, render_report(data))
        .with_context(|| format!("writing the report {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::GreyImage;

    /// A fisheye-sized grey image of a seeded noise (the worst case for
    /// the PNG's size).
    fn noise(width: usize, height: usize, seed: u64) -> GreyImage {
        let mut state = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
        let data = (0..width * height)
            .map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (state >> 56) as u8
            })
            .collect();
        GreyImage {
            width,
            height,
            data,
        }
    }

    #[test]
    fn an_empty_report_says_what_is_missing() {
        let page = render_report(&ReportData::default());
        assert!(page.starts_with("<!DOCTYPE html>") && page.ends_with("</html>\n"));
        for section in [
            "settings",
            "trajectory",
            "depth",
            "mesh",
            "metrics",
            "timing",
        ] {
            assert!(
                page.contains(&format!("<section id=\"{section}\">")),
                "{section}"
            );
        }
        for note in [
            "no ground truth: no metrics",
            "no mesh: nothing was fused",
            "no depth maps shown",
            "no poses",
            "no stage times",
        ] {
            assert!(page.contains(note), "{note}");
        }
        assert!(!page.contains("<img"));
        assert!(page.contains("id=\"report-check\""));
        // No network: the only address is the SVG namespace.
        let svg_ns = page.matches("xmlns=\"http://www.w3.org/2000/svg\"").count();
        assert_eq!(page.matches("http").count(), svg_ns);
    }

    #[test]
    fn caller_strings_are_escaped_everywhere() {
        let evil = "<script>alert('x')</script>&\"";
        let data = ReportData {
            title: evil.into(),
            data_path: evil.into(),
            settings: vec![(evil.into(), evil.into())],
            metrics: vec![MetricSection {
                title: evil.into(),
                rows: vec![
                    MetricRow::text(evil, evil, evil),
                    MetricRow::number("ATE RMSE", 0.01234, "m"),
                ],
            }],
            stages: vec![(evil.into(), 1.0)],
            notes: vec![evil.into()],
            depth_previews: vec![DepthPreview {
                frame: 1,
                images: vec![],
                depth: DepthImage::Png(vec![]),
                caption: evil.into(),
            }],
            ..ReportData::default()
        };
        let page = render_report(&data);
        assert!(!page.contains("<script>alert"));
        assert!(page.contains("&lt;script&gt;alert(&#39;x&#39;)&lt;/script&gt;&amp;&quot;"));
        assert!(page.contains("0.01234"));
        // The corrupt depth PNG became a note.
        assert!(page.contains("frame 1 depth: not a readable image"));
    }

    #[test]
    fn four_previews_of_noise_stay_small() {
        let previews = (0..4)
            .map(|f| DepthPreview {
                frame: f,
                images: (0..4).map(|k| noise(800, 768, 4 * f + k)).collect(),
                depth: DepthImage::Rgb {
                    width: 640,
                    height: 160,
                    pixels: noise(640 * 3, 160, 99 + f).data,
                },
                caption: String::new(),
            })
            .collect();
        let data = ReportData {
            depth_previews: previews,
            ..ReportData::default()
        };
        let page = render_report(&data);
        assert_eq!(page.matches("<img").count(), 4 * 5);
        assert!(page.len() < 5_000_000, "{} bytes", page.len());
    }

    #[test]
    fn write_report_names_the_file_it_cannot_write() {
        let path = Path::new("/nonexistent-folder-of-omnislam/report.html");
        let err = write_report(path, &ReportData::default()).unwrap_err();
        assert!(format!("{err:#}").contains("/nonexistent-folder-of-omnislam/report.html"));
    }
}
