//! Inputs that once hung: a PLY whose vertex element claims 2^64 − 1 items
//! and has no properties (`eval map` looped forever).

use std::path::PathBuf;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_omnislam"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "omnislam-input-robustness-{}-{name}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn eval_map_refuses_a_property_less_vertex_element_at_once() {
    let dir = tmp("ply");
    let h = dir.join("h.ply");
    std::fs::write(
        &h,
        "ply\nformat ascii 1.0\nelement vertex 18446744073709551615\nend_header\n",
    )
    .unwrap();
    let o = bin()
        .args(["eval", "map", "--pred"])
        .arg(&h)
        .arg("--gt")
        .arg(&h)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("h.ply") && err.contains("no property x"),
        "{err}"
    );
}
