//! Times the report's mesh preview on a large synthetic mesh: a rolling
//! terrain of `N × N` vertices (`2 (N−1)²` triangles; N = 708 gives
//! 1 000 000) with a row of boxes on it. Prints the render and PNG times;
//! with `--out FILE.png` also writes the preview. `docs/report.md` has the
//! figures and the command.

use omnislam_sim::map::Mesh;
use omnislam_sim::report::embed::encode_png;
use omnislam_sim::report::{render_mesh, MeshView};
use std::time::Instant;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args
        .iter()
        .position(|a| a == "--side")
        .and_then(|i| args.get(i + 1))
        .map_or(Ok(708), |s| s.parse())?;
    let out = args
        .iter()
        .position(|a| a == "--out")
        .and_then(|i| args.get(i + 1));
    // Terrain 60 m × 40 m, heights up to ±1.5 m, plus 5 m bumps.
    let mut mesh = Mesh::default();
    for r in 0..n {
        for c in 0..n {
            let (x, z) = (
                60.0 * c as f32 / (n - 1) as f32,
                40.0 * r as f32 / (n - 1) as f32,
            );
            let bump = if (x % 12.0) < 4.0 && (z % 20.0) < 6.0 {
                5.0
            } else {
                0.0
            };
            let height = 1.5 * (x * 0.3).sin() * (z * 0.2).cos() + bump;
            mesh.vertices.push([x, -height, z]);
        }
    }
    for r in 0..n - 1 {
        for c in 0..n - 1 {
            let i = (r * n + c) as u32;
            let n = n as u32;
            mesh.triangles.push([i, i + 1, i + n + 1]);
            mesh.triangles.push([i, i + n + 1, i + n]);
        }
    }
    let start = Instant::now();
    let image = render_mesh(&mesh, &MeshView::default()).expect("a mesh to draw");
    let render = start.elapsed().as_secs_f64();
    let start = Instant::now();
    let png = encode_png(
        &image.rgb,
        image.width,
        image.height,
        image::ExtendedColorType::Rgb8,
    )?;
    let encode = start.elapsed().as_secs_f64();
    println!(
        "{} triangles, {} × {} preview: render {:.0} ms, PNG {:.0} ms ({} bytes)",
        mesh.triangles.len(),
        image.width,
        image.height,
        render * 1e3,
        encode * 1e3,
        png.len()
    );
    if let Some(out) = out {
        std::fs::write(out, &png)?;
    }
    Ok(())
}
