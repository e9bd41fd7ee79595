//! Micro-benchmarks of lavapipe's memory paths (diagnosis only): each GLSL
//! file given on the command line is compiled with `glslc` at run time and
//! dispatched over `n` invocations (local size 64) with two 80 MB buffers
//! bound (binding 0 storage, binding 1 texel view, binding 2 storage, binding 3
//! scalar `r32f` texel view of the same memory as binding 0).
//!
//! `cargo run --release -p omnislam-vulkan --example lvp_micro -- N A.comp B.comp …`

use omnislam_vulkan::buffer::Buffer;
use omnislam_vulkan::commands::Commands;
use omnislam_vulkan::kernel::Kernel;
use omnislam_vulkan::Context;
use std::process::Command;
use std::time::Instant;

fn process_cpu() -> f64 {
    let s = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let rest = s.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<&str> = rest.split_whitespace().collect();
    let t = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (t(11) + t(12)) / 100.0
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let n: u64 = args[0].parse().expect("n");
    let ctx = Context::new(None).expect("vk");
    let d = ctx.device();
    let words = 20 << 20;
    let a = Buffer::new(d, words).expect("a");
    let b = Buffer::new(d, words).expect("b");
    let c = Buffer::new(d, words).expect("c");
    let mut cmds = Commands::new(d).expect("cmds");
    for src in &args[1..] {
        let spv = format!("/tmp/lvp_micro_{}.spv", std::process::id());
        let st = Command::new("glslc")
            .args(["--target-env=vulkan1.1", "-O", "-o", &spv, src])
            .status()
            .expect("glslc");
        assert!(st.success(), "{src}");
        let bytes = std::fs::read(&spv).expect("spv");
        let name: &'static str = Box::leak(src.clone().into_boxed_str());
        let k = Kernel::specialized(
            d,
            name,
            &bytes,
            4,
            1,
            64,
            &[],
            0b010 | omnislam_vulkan::kernel::scalar_texel_bit(3),
        )
        .expect("kernel");
        let mut best = f64::MAX;
        let mut best_cpu = f64::MAX;
        for _ in 0..4 {
            let (t0, c0) = (Instant::now(), process_cpu());
            cmds.dispatch(&k, &[&a, &b, &c, &a], &[n as u32], n)
                .expect("dispatch");
            cmds.submit().expect("submit");
            best = best.min(t0.elapsed().as_secs_f64());
            best_cpu = best_cpu.min(process_cpu() - c0);
        }
        println!(
            "{src:<40} wall {:>7.1} ms  cpu {:>7.1} ms  {:>6.2} ns/inv (cpu)",
            best * 1e3,
            best_cpu * 1e3,
            best_cpu * 1e9 / n as f64
        );
    }
}
