//! The page: escaping, number formatting and the sections of
//! `report.html` put together (the figures come from their own files).

use super::data::{DepthImage, DepthPreview, MetricSection, MetricValue, ReportData};
use super::embed::{data_uri, downscale_grey, encode_png};
use super::mesh_preview::render_mesh_with_path;
use super::svg_trajectory::{trajectory_svg_with_loops, LoopOverlay};
use super::timing::{stage_table, state_strip};
use super::{DEPTH_MAX_WIDTH, FISHEYE_WIDTH};
use image::ExtendedColorType;
use std::fmt::Write;

/// `text` safe inside HTML text and attribute values (`&`, `<`, `>`, `"`,
/// `'` as character references).
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// `v` with 4 significant digits (`0.1234`, `12.34`, `1234`), in
/// exponent form below 0.001 and from 100 000 on; `n/a` when not finite.
pub fn format_number(v: f64) -> String {
    if !v.is_finite() {
        return "n/a".into();
    }
    if v == 0.0 {
        return "0".into();
    }
    let magnitude = v.abs().log10().floor();
    if !(-3.0..5.0).contains(&magnitude) {
        return format!("{v:.3e}");
    }
    let decimals = (3.0 - magnitude).max(0.0) as usize;
    format!("{v:.decimals$}")
}

/// The style sheet (no external fonts or files).
const STYLE: &str = "
body{font-family:sans-serif;margin:24px auto;max-width:1200px;padding:0 16px;color:#222;background:#fff}
h1{font-size:22px;margin-bottom:4px}h2{font-size:17px;margin-top:28px;border-bottom:1px solid #ccc}
table{border-collapse:collapse;margin:6px 0}td,th{border:1px solid #ccc;padding:3px 8px;text-align:left;font-size:13px}
th{background:#f0f0f0}td.num{text-align:right;font-variant-numeric:tabular-nums}
td.bar{width:320px}td.bar div{background:#4a7fc0;height:12px}
.none{color:#a00}.muted{color:#666;font-size:13px}code{background:#f4f4f4;padding:1px 4px}
figure.depth{display:flex;flex-wrap:wrap;gap:10px;align-items:flex-start;margin:10px 0;padding:8px;border:1px solid #ddd}
figure.depth figcaption{width:100%;font-weight:bold;font-size:13px}
.fisheye{display:grid;grid-template-columns:repeat(2,auto);gap:2px}.fisheye img{display:block}
.depthmap img{display:block;max-width:640px;height:auto}.depthmap p{margin:2px 0;font-size:12px;color:#555}
img.mesh{border:1px solid #ccc;max-width:100%;height:auto}
";

/// Records errors (script errors, and resources that fail to load, which
/// reach `window` in the capture phase) before anything else runs.
const ERROR_TRAP: &str = "<script>window.reportErrors=[];window.addEventListener('error',function(e){window.reportErrors.push(e.message||((e.target&&e.target.tagName)||'?')+' failed to load')},true);</script>";

/// After `load`: every image decoded (`naturalWidth > 0`) and no error
/// recorded sets `#report-check` to `ok`, else to `FAILED` and why; a
/// headless browser's DOM dump shows which (the browser test reads it).
const LOAD_CHECK: &str = "<script>window.addEventListener('load',function(){var bad=[];for(var i=0;i<document.images.length;i++){var im=document.images[i];if(!im.complete||im.naturalWidth===0)bad.push(im.alt||('image '+i));}var el=document.getElementById('report-check');var errs=window.reportErrors;if(bad.length||errs.length){el.setAttribute('data-state','failed');el.textContent='report-check: FAILED: images not decoded: ['+bad.join(', ')+'], errors: ['+errs.join(', ')+']';}else{el.setAttribute('data-state','ok');el.textContent='report-check: ok, '+document.images.length+' images';}});</script>";

/// An `<img>` of the PNG `png`, or a note saying why there is none.
fn img(png: anyhow::Result<Vec<u8>>, alt: &str, class: &str) -> String {
    match png {
        Ok(png) => format!(
            "<img class=\"{class}\" alt=\"{}\" src=\"{}\">",
            escape(alt),
            data_uri("image/png", &png)
        ),
        Err(e) => format!(
            "<p class=\"none\">{}: {}</p>",
            escape(alt),
            escape(&format!("{e:#}"))
        ),
    }
}

/// The PNG to embed for a depth map: a PNG as given when it decodes and
/// is at most [`DEPTH_MAX_WIDTH`] wide, else the pixels (shrunk when too
/// wide) encoded.
fn depth_png(depth: &DepthImage) -> anyhow::Result<Vec<u8>> {
    let rgb = match depth {
        DepthImage::Png(bytes) => {
            let decoded = image::load_from_memory(bytes)
                .map_err(|e| anyhow::anyhow!("not a readable image: {e}"))?;
            if decoded.width() as usize <= DEPTH_MAX_WIDTH {
                return Ok(bytes.clone());
            }
            decoded.to_rgb8()
        }
        DepthImage::Rgb {
            width,
            height,
            pixels,
        } => {
            let fits = width.checked_mul(*height).and_then(|n| n.checked_mul(3));
            anyhow::ensure!(
                fits == Some(pixels.len()) && *width > 0 && *height > 0,
                "{} RGB bytes do not make a {width} × {height} image",
                pixels.len()
            );
            image::RgbImage::from_raw(*width as u32, *height as u32, pixels.clone())
                .ok_or_else(|| anyhow::anyhow!("{width} × {height} is too large"))?
        }
    };
    let rgb = if rgb.width() as usize > DEPTH_MAX_WIDTH {
        let h = (rgb.height() as usize * DEPTH_MAX_WIDTH / rgb.width() as usize).max(1);
        image::imageops::resize(
            &rgb,
            DEPTH_MAX_WIDTH as u32,
            h as u32,
            image::imageops::FilterType::Triangle,
        )
    } else {
        rgb
    };
    encode_png(
        rgb.as_raw(),
        rgb.width() as usize,
        rgb.height() as usize,
        ExtendedColorType::Rgb8,
    )
}

/// One depth preview: the fisheye images (2 × 2) beside the depth map.
fn depth_figure(preview: &DepthPreview) -> String {
    let mut s = format!(
        "<figure class=\"depth\"><figcaption>frame {}</figcaption><div class=\"fisheye\">",
        preview.frame
    );
    for (k, image) in preview.images.iter().enumerate() {
        let alt = format!("frame {} camera {}", preview.frame, k + 1);
        let png = if image.width == 0
            || image.height == 0
            || image.data.len() != image.width * image.height
        {
            Err(anyhow::anyhow!(
                "{} bytes do not make a {} × {} image",
                image.data.len(),
                image.width,
                image.height
            ))
        } else {
            let small = downscale_grey(image, FISHEYE_WIDTH);
            encode_png(
                &small.data,
                small.width,
                small.height,
                ExtendedColorType::L8,
            )
        };
        s.push_str(&img(png, &alt, "fisheye"));
    }
    if preview.images.is_empty() {
        s.push_str("<p class=\"muted\">no images</p>");
    }
    s.push_str("</div><div class=\"depthmap\">");
    s.push_str(&img(
        depth_png(&preview.depth),
        &format!("frame {} depth", preview.frame),
        "depth",
    ));
    let _ = write!(
        s,
        "<p>inverse depth, turbo: near = red, far = blue{}{}</p></div></figure>",
        if preview.caption.is_empty() { "" } else { "; " },
        escape(&preview.caption)
    );
    s
}

/// A metric table.
fn metric_table(section: &MetricSection) -> String {
    let mut s = format!(
        "<h3>{}</h3><table class=\"metrics\"><thead><tr><th>metric</th><th>value</th><th>unit / note</th></tr></thead><tbody>",
        escape(&section.title)
    );
    for row in &section.rows {
        let value = match &row.value {
            MetricValue::Number(v) => format_number(*v),
            MetricValue::Text(t) => escape(t),
        };
        let _ = write!(
            s,
            "<tr><td>{}</td><td class=\"num\">{value}</td><td>{}</td></tr>",
            escape(&row.name),
            escape(&row.unit)
        );
    }
    if section.rows.is_empty() {
        s.push_str("<tr><td colspan=\"3\" class=\"muted\">no rows</td></tr>");
    }
    s.push_str("</tbody></table>");
    s
}

/// The trajectory's summary line: poses, keyframes, path lengths.
fn trajectory_summary(data: &ReportData) -> String {
    let length = |points: &mut dyn Iterator<Item = [f64; 3]>| -> f64 {
        let points: Vec<[f64; 3]> = points.filter(|p| p.iter().all(|c| c.is_finite())).collect();
        points
            .windows(2)
            .map(|w| {
                (0..3)
                    .map(|k| (w[1][k] - w[0][k]).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .sum()
    };
    let keyframes = data.trajectory.iter().filter(|p| p.keyframe).count();
    let est = length(&mut data.trajectory.iter().map(|p| p.position));
    let mut s = format!(
        "<p class=\"muted\">{} poses, {keyframes} keyframes, path {} m",
        data.trajectory.len(),
        format_number(est)
    );
    match &data.ground_truth {
        Some(gt) => {
            let _ = write!(
                s,
                "; ground truth: {} poses, path {} m",
                gt.len(),
                format_number(length(&mut gt.iter().copied()))
            );
        }
        None => s.push_str("; no ground truth"),
    }
    s.push_str(". Seen from above: world x to the right, z up the page, height = −y.</p>");
    s
}

/// The whole page (see [`super::render_report`]).
pub fn page(data: &ReportData) -> String {
    let mut s = String::with_capacity(1 << 20);
    let title = escape(&data.title);
    let _ = write!(
        s,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><meta name=\"viewport\" content=\"width=device-width\"><title>{title}</title>{ERROR_TRAP}<style>{STYLE}</style></head><body>\n<h1>{title}</h1><p>dataset: <code>{}</code></p>\n",
        escape(&data.data_path)
    );

    s.push_str("<section id=\"settings\"><h2>Settings</h2>");
    if data.settings.is_empty() {
        s.push_str("<p class=\"muted\">no settings given</p>");
    } else {
        s.push_str("<table class=\"settings\"><tbody>");
        for (k, v) in &data.settings {
            let _ = write!(s, "<tr><th>{}</th><td>{}</td></tr>", escape(k), escape(v));
        }
        s.push_str("</tbody></table>");
    }
    s.push_str("</section>\n");

    s.push_str("<section id=\"trajectory\"><h2>Trajectory (top view)</h2>");
    s.push_str(&trajectory_svg_with_loops(
        &data.trajectory,
        data.ground_truth.as_deref(),
        &LoopOverlay {
            closed: data.closed_trajectory.clone(),
            loops: data.loops.clone(),
        },
    ));
    s.push_str(&trajectory_summary(data));
    s.push_str("</section>\n");

    s.push_str("<section id=\"depth\"><h2>Depth maps</h2>");
    if data.depth_previews.is_empty() {
        s.push_str("<p class=\"muted\">no depth maps shown</p>");
    }
    for preview in &data.depth_previews {
        s.push_str(&depth_figure(preview));
        s.push('\n');
    }
    s.push_str("</section>\n");

    s.push_str("<section id=\"mesh\"><h2>Mesh</h2>");
    let path: Vec<[f64; 3]> = data.trajectory.iter().map(|p| p.position).collect();
    match &data.mesh {
        None => s.push_str("<p class=\"none\">no mesh: nothing was fused</p>"),
        Some(mesh) => match render_mesh_with_path(mesh, &data.mesh_view, &path) {
            None => s.push_str("<p class=\"none\">the mesh has no triangle to draw</p>"),
            Some(image) => {
                s.push_str(&img(
                    encode_png(
                        &image.rgb,
                        image.width,
                        image.height,
                        ExtendedColorType::Rgb8,
                    ),
                    "mesh preview",
                    "mesh",
                ));
                let _ = write!(
                    s,
                    "<p class=\"muted\">{} vertices, {} triangles ({} drawn); orthographic view from above at {:.0}° looking towards azimuth {:.0}° (0 = +z, 90 = +x), coloured by height (the trajectory's ramp), Lambert shading, backs of surfaces left out; the estimated trajectory in black where no surface hides it.</p>",
                    mesh.vertices.len(),
                    mesh.triangles.len(),
                    image.triangles,
                    data.mesh_view.elevation.to_degrees(),
                    image.azimuth.to_degrees()
                );
            }
        },
    }
    s.push_str("</section>\n");

    s.push_str("<section id=\"metrics\"><h2>Metrics</h2>");
    if data.metrics.is_empty() {
        s.push_str("<p class=\"none\">no ground truth: no metrics</p>");
    }
    for section in &data.metrics {
        s.push_str(&metric_table(section));
    }
    s.push_str("</section>\n");

    s.push_str("<section id=\"timing\"><h2>Time per stage</h2>");
    s.push_str(&stage_table(&data.stages));
    s.push_str("<h3>Tracking state</h3>");
    s.push_str(&state_strip(&data.trajectory));
    s.push_str("</section>\n");

    if !data.notes.is_empty() {
        s.push_str("<section id=\"notes\"><h2>Notes</h2><ul>");
        for note in &data.notes {
            let _ = write!(s, "<li>{}</li>", escape(note));
        }
        s.push_str("</ul></section>\n");
    }
    let _ = write!(
        s,
        "<p id=\"report-check\" data-state=\"pending\" class=\"muted\">report-check: pending</p>{LOAD_CHECK}\n</body></html>\n"
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escape_replaces_the_five_specials() {
        assert_eq!(
            escape(r#"<a href="x">Tom & 'Jerry'</a>"#),
            "&lt;a href=&quot;x&quot;&gt;Tom &amp; &#39;Jerry&#39;&lt;/a&gt;"
        );
        assert_eq!(escape("plain ünïcode 360°"), "plain ünïcode 360°");
        assert_eq!(escape("&amp;"), "&amp;amp;");
    }

    #[test]
    fn numbers_keep_four_significant_digits() {
        assert_eq!(format_number(0.123456), "0.1235");
        assert_eq!(format_number(12.3456), "12.35");
        assert_eq!(format_number(1234.56), "1235");
        assert_eq!(format_number(-0.5), "-0.5000");
        assert_eq!(format_number(0.0), "0");
        assert_eq!(format_number(0.00012), "1.200e-4");
        assert_eq!(format_number(123456.0), "1.235e5");
        assert_eq!(format_number(f64::NAN), "n/a");
        assert_eq!(format_number(f64::INFINITY), "n/a");
    }

    #[test]
    fn bad_depth_images_become_notes() {
        let bad = DepthImage::Rgb {
            width: 4,
            height: 4,
            pixels: vec![0; 5],
        };
        assert!(depth_png(&bad).is_err());
        assert!(depth_png(&DepthImage::Png(b"not a png".to_vec())).is_err());
        // A valid PNG narrow enough is embedded byte for byte.
        let png = encode_png(&[9; 12], 2, 2, ExtendedColorType::Rgb8).unwrap();
        assert_eq!(depth_png(&DepthImage::Png(png.clone())).unwrap(), png);
        // Too wide: shrunk to DEPTH_MAX_WIDTH.
        let wide = DepthImage::Rgb {
            width: 2 * DEPTH_MAX_WIDTH,
            height: 10,
            pixels: vec![50; 2 * DEPTH_MAX_WIDTH * 10 * 3],
        };
        let small = image::load_from_memory(&depth_png(&wide).unwrap()).unwrap();
        assert_eq!(
            (small.width() as usize, small.height()),
            (DEPTH_MAX_WIDTH, 5)
        );
    }
}
