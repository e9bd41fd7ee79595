//! Compiles `shaders/*.comp` (GLSL compute shaders) to SPIR-V with `glslc`
//! and validates each module with `spirv-val`; the `.spv` files land in
//! `OUT_DIR` and are embedded by `src/shaders.rs`.
//!
//! Needs the Debian packages `glslc` and `spirv-tools` (override the tools
//! with the `GLSLC` and `SPIRV_VAL` environment variables).

use std::path::{Path, PathBuf};
use std::process::Command;

fn tool(var: &str, default: &str) -> String {
    std::env::var(var).unwrap_or_else(|_| default.to_owned())
}

fn run(cmd: &mut Command, what: &str, hint: &str) {
    match cmd.output() {
        Ok(out) if out.status.success() => {}
        Ok(out) => panic!(
            "{what} failed:\n{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        ),
        Err(e) => panic!("cannot run {what} ({e}): {hint}"),
    }
}

fn main() {
    let out_dir = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR"));
    let glslc = tool("GLSLC", "glslc");
    let spirv_val = tool("SPIRV_VAL", "spirv-val");
    println!("cargo:rerun-if-env-changed=GLSLC");
    println!("cargo:rerun-if-env-changed=SPIRV_VAL");
    println!("cargo:rerun-if-changed=shaders");
    let dir = Path::new("shaders");
    let mut shaders: Vec<PathBuf> = std::fs::read_dir(dir)
        .expect("vulkan_kernels/shaders exists")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "comp"))
        .collect();
    shaders.sort();
    for src in &shaders {
        println!("cargo:rerun-if-changed={}", src.display());
        let stem = src
            .file_stem()
            .and_then(|s| s.to_str())
            .expect("utf-8 shader name");
        let spv = out_dir.join(format!("{stem}.spv"));
        run(
            Command::new(&glslc)
                .args(["--target-env=vulkan1.1", "-O", "-Werror", "-o"])
                .arg(&spv)
                .arg(src),
            &format!("glslc on {}", src.display()),
            "install the Debian package `glslc` (or set GLSLC to the compiler)",
        );
        run(
            Command::new(&spirv_val)
                .args(["--target-env", "vulkan1.1"])
                .arg(&spv),
            &format!("spirv-val on {}", spv.display()),
            "install the Debian package `spirv-tools` (or set SPIRV_VAL)",
        );
    }
}
