//! `report.html` in a real browser: the page of a full report is loaded in
//! headless Chromium, whose DOM dump must show the page's own load check
//! passed (every image decoded, no error), and whose screenshot must be a
//! picture, not a blank page. The same check on a page with one corrupt
//! image must fail, so the check can fail.
//!
//! Skipped (loudly, see `omnislam_sim::samples::skip`) where no Chromium
//! is installed; under `CI=true` that is a failure (`scripts/setup.sh`
//! installs Debian's `chromium`). `OMNISLAM_CHROMIUM` names another
//! browser binary.

use omnislam_sim::dataset::GreyImage;
use omnislam_sim::map::Mesh;
use omnislam_sim::report::{
    render_report, write_report, DepthImage, DepthPreview, MetricRow, MetricSection, ReportData,
    ReportPose, TrackingState,
};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The Chromium binary: `OMNISLAM_CHROMIUM`, else the first of the usual
/// names found on `PATH`.
fn chromium() -> Option<PathBuf> {
    if let Some(path) = std::env::var_os("OMNISLAM_CHROMIUM") {
        return Some(PathBuf::from(path));
    }
    let path = std::env::var_os("PATH")?;
    [
        "chromium",
        "chromium-browser",
        "google-chrome",
        "google-chrome-stable",
    ]
    .iter()
    .flat_map(|name| std::env::split_paths(&path).map(move |dir| dir.join(name)))
    .find(|p| p.is_file())
}

/// Runs the headless browser on `page` with `args`, in a profile of its
/// own under `work`; its stdout. Fails after 60 s.
fn headless(browser: &Path, work: &Path, args: &[String], page: &Path) -> String {
    let profile = work.join("profile");
    let mut child = Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
            "--disable-dev-shm-usage",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(args)
        .arg(format!("file://{}", page.display()))
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap_or_else(|e| panic!("starting {}: {e}", browser.display()));
    let stdout = child.stdout.take().unwrap();
    let reader = std::thread::spawn(move || std::io::read_to_string(stdout).unwrap());
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            assert!(
                status.success(),
                "{} exited with {status}",
                browser.display()
            );
            break;
        }
        if start.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            panic!("{} ran over 60 s on {}", browser.display(), page.display());
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    reader.join().unwrap()
}

/// The load check's element `<p id="report-check" …>…</p>` in a DOM
/// dump (the page's script sets its state and text after `load`).
fn check_element(dom: &str) -> &str {
    let start = dom
        .find("<p id=\"report-check\"")
        .unwrap_or_else(|| panic!("no report-check element in the DOM dump: {dom:.300}"));
    let end = start + dom[start..].find("</p>").unwrap() + 4;
    &dom[start..end]
}

/// A fisheye-like test image: a bright disc with rings, seeded.
fn fisheye(size: usize, seed: usize) -> GreyImage {
    let c = size as f64 / 2.0;
    let data = (0..size * size)
        .map(|i| {
            let (x, y) = ((i % size) as f64 - c, (i / size) as f64 - c);
            let r = x.hypot(y) / c;
            if r > 0.95 {
                0
            } else {
                (128.0 + 100.0 * (r * (10 + seed) as f64).sin() * (x * 0.05).cos()) as u8
            }
        })
        .collect();
    GreyImage {
        width: size,
        height: size,
        data,
    }
}

/// A mesh of a floor with a box on it (metres, y down).
fn floor_and_box() -> Mesh {
    let mut mesh = Mesh::default();
    let mut quad = |corners: [[f32; 3]; 4]| {
        let base = mesh.vertices.len() as u32;
        mesh.vertices.extend(corners);
        mesh.triangles
            .extend([[base, base + 1, base + 2], [base, base + 2, base + 3]]);
    };
    quad([
        [-10.0, 0.0, -10.0],
        [10.0, 0.0, -10.0],
        [10.0, 0.0, 10.0],
        [-10.0, 0.0, 10.0],
    ]);
    let (a, b, h) = (-2.0, 2.0, -3.0);
    quad([[a, h, a], [b, h, a], [b, h, b], [a, h, b]]);
    quad([[a, 0.0, a], [b, 0.0, a], [b, h, a], [a, h, a]]);
    quad([[a, 0.0, b], [b, 0.0, b], [b, h, b], [a, h, b]]);
    quad([[a, 0.0, a], [a, 0.0, b], [a, h, b], [a, h, a]]);
    quad([[b, 0.0, a], [b, 0.0, b], [b, h, b], [b, h, a]]);
    mesh
}

/// A report with every section filled: a climbing loop with its ground
/// truth, two depth previews (one as RGB pixels, one as a PNG), a mesh,
/// metrics, stage times and a few lost frames.
fn full_report() -> ReportData {
    let n = 300;
    let trajectory: Vec<ReportPose> = (0..n)
        .map(|i| {
            let a = i as f64 / n as f64 * std::f64::consts::TAU;
            ReportPose {
                t: i as f64 * 0.1,
                position: [8.0 * a.cos(), -0.5 * a, 5.0 * a.sin()],
                keyframe: i % 10 == 0,
                state: match i {
                    0 => TrackingState::Initializing,
                    100..=104 => TrackingState::Lost,
                    _ => TrackingState::Tracking,
                },
            }
        })
        .collect();
    let ground_truth = trajectory
        .iter()
        .map(|p| [p.position[0] * 1.02, p.position[1], p.position[2] * 0.98])
        .collect();
    let depth_rgb: Vec<u8> = (0..640 * 160)
        .flat_map(|i| {
            let t = (i % 640) as f32 / 639.0;
            omnislam_sim::depth::colour::turbo(t)
        })
        .collect();
    let mut depth_png = Vec::new();
    image::write_buffer_with_format(
        &mut std::io::Cursor::new(&mut depth_png),
        &depth_rgb,
        640,
        160,
        image::ExtendedColorType::Rgb8,
        image::ImageFormat::Png,
    )
    .unwrap();
    ReportData {
        title: "omnislam run: browser test <&>".into(),
        data_path: "/tmp/some data/".into(),
        settings: vec![
            ("backend".into(), "cpu".into()),
            ("depth every".into(), "4".into()),
        ],
        trajectory,
        ground_truth: Some(ground_truth),
        depth_previews: vec![
            DepthPreview {
                frame: 1,
                images: (0..4).map(|k| fisheye(480, k)).collect(),
                depth: DepthImage::Rgb {
                    width: 640,
                    height: 160,
                    pixels: depth_rgb,
                },
                caption: "estimated, cpu".into(),
            },
            DepthPreview {
                frame: 9,
                images: (0..4).map(|k| fisheye(480, k + 4)).collect(),
                depth: DepthImage::Png(depth_png),
                caption: "ground truth".into(),
            },
        ],
        mesh: Some(floor_and_box()),
        metrics: vec![MetricSection {
            title: "Trajectory".into(),
            rows: vec![MetricRow::number("ATE RMSE", 0.123, "m")],
        }],
        stages: vec![("odometry".into(), 45.0), ("depth".into(), 120.0)],
        notes: vec!["a test page".into()],
        ..ReportData::default()
    }
}

#[test]
fn report_loads_in_headless_chromium() {
    let Some(browser) = chromium() else {
        omnislam_sim::samples::skip(
            "no Chromium found (install Debian's `chromium`, see scripts/setup.sh, or set OMNISLAM_CHROMIUM)",
        );
        return;
    };
    let work = Path::new(env!("CARGO_TARGET_TMPDIR")).join("report_browser");
    let _ = std::fs::remove_dir_all(&work);
    std::fs::create_dir_all(&work).unwrap();
    let data = full_report();
    let good = work.join("report.html");
    write_report(&good, &data).unwrap();
    // The same page with the first image's bytes broken.
    let broken = work.join("broken.html");
    let page = render_report(&data);
    let marker = "data:image/png;base64,";
    let at = page.find(marker).unwrap() + marker.len();
    std::fs::write(&broken, format!("{}AAAA{}", &page[..at], &page[at + 8..])).unwrap();
    let images = page.matches("<img").count();
    assert_eq!(images, 2 * 5 + 1);

    // The good page's DOM dump and screenshot in one run, the broken
    // page's dump beside it (a few seconds in all).
    let shot = work.join("report.png");
    let [good_dom, broken_dom] = std::thread::scope(|s| {
        let runs = [
            (
                work.join("good"),
                vec![
                    "--dump-dom".to_string(),
                    format!("--screenshot={}", shot.display()),
                    "--window-size=1280,2400".to_string(),
                    "--hide-scrollbars".to_string(),
                ],
                &good,
            ),
            (work.join("broken"), vec!["--dump-dom".to_string()], &broken),
        ]
        .map(|(dir, args, page)| {
            let browser = &browser;
            s.spawn(move || headless(browser, &dir, &args, page))
        });
        runs.map(|r| r.join().unwrap())
    });

    assert_eq!(
        check_element(&good_dom),
        format!("<p id=\"report-check\" data-state=\"ok\" class=\"muted\">report-check: ok, {images} images</p>"),
        "the page's load check did not pass"
    );
    let failed = check_element(&broken_dom);
    assert!(
        failed.contains("data-state=\"failed\"")
            && failed.contains("images not decoded: [frame 1 camera 1]"),
        "a corrupt image went unnoticed: {failed}"
    );

    // The screenshot: the page's size, and a picture (many colours, much
    // ink), not a blank or an error page.
    let png = image::open(&shot).unwrap().to_rgb8();
    assert_eq!((png.width(), png.height()), (1280, 2400));
    let ink = png
        .pixels()
        .filter(|p| p.0.iter().any(|&c| c < 200))
        .count();
    let mut colours: Vec<[u8; 3]> = png.pixels().map(|p| p.0).collect();
    colours.sort_unstable();
    colours.dedup();
    assert!(
        ink > png.len() / 3 / 20,
        "{ink} dark pixels of {}: a blank page",
        png.len() / 3
    );
    assert!(
        colours.len() > 1000,
        "{} colours: no figures",
        colours.len()
    );
    eprintln!(
        "report {} ({} bytes), screenshot {}",
        good.display(),
        std::fs::metadata(&good).unwrap().len(),
        shot.display()
    );
}
