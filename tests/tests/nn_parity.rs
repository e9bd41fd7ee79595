//! GPU–CPU parity of the depth networks on lavapipe (or the device
//! `OMNISLAM_VULKAN_DEVICE` selects): each layer kernel of
//! `omnislam_vulkan::nn` against its `core::nn` twin on random input, and
//! the whole Vulkan forward pass against the CPU's and the PyTorch
//! fixture's (`training/fixtures/nn_fixture.safetensors`), all within 1e-3
//! relative to each tensor's scale.
//!
//! Without a Vulkan driver (or the fixture) the tests say loudly that they
//! were skipped; under `CI=true` that is a failure.

use omnislam_core::nn::feature_sweep::sweep_sphere;
use omnislam_core::nn::{Conv2d, Conv3d, Deconv3d, Epilogue, Shape2d, Shape3d};
use omnislam_sim::depth::net_cpu::forward;
use omnislam_sim::depth::net_fixture::{fixture_path, relative_error, NetFixture};
use omnislam_sim::depth::net_gpu::GpuNet;
use omnislam_sim::samples::skip;
use omnislam_tests::vulkan;
use omnislam_vulkan::buffer::Buffer;
use omnislam_vulkan::commands::Commands;
use omnislam_vulkan::nn::{GpuEpilogue, GpuLayer, NnKernels};
use std::collections::BTreeMap;

/// `n` values in `[−1, 1)` from a 64-bit LCG seeded with `seed`.
fn random(n: usize, seed: u64) -> Vec<f32> {
    let mut s = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
    (0..n)
        .map(|_| {
            s = s
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            ((s >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
        })
        .collect()
}

fn upload(ctx: &omnislam_vulkan::Context, data: &[f32]) -> Buffer {
    let mut b = Buffer::new(ctx.device(), data.len()).unwrap();
    b.write_f32(0, data).unwrap();
    b
}

fn rel(got: &[f32], want: &[f32]) -> f32 {
    assert_eq!(got.len(), want.len());
    relative_error(got, want, 1)
}

#[test]
fn layer_kernels_match_their_cpu_twins() {
    let Some(ctx) = vulkan() else { return };
    let k = NnKernels::new(&ctx).unwrap();
    let d = ctx.device();
    let mut cmds = Commands::new(d).unwrap();

    // 2D conv: 5×5 stride 2, and 3×3 dilation 3 with a residual.
    let s = Shape2d::new(3, 13, 18);
    let x = random(s.len(), 1);
    for (kk, st, p, dil, res) in [(5, 2, 2, 1, false), (3, 1, 3, 3, true)] {
        let w = random(4 * 3 * kk * kk, 2);
        let b = random(4, 3);
        let c = Conv2d {
            weight: &w,
            bias: &b,
            in_channels: 3,
            out_channels: 4,
            kernel: kk,
            stride: st,
            padding: p,
            dilation: dil,
        };
        let os = c.output_shape(s).unwrap();
        let r = random(os.len(), 4);
        let epi = if res {
            Epilogue::AddRelu(&r)
        } else {
            Epilogue::Relu
        };
        let mut want = vec![0f32; os.len()];
        c.run(&x, s, epi, 0, &mut want).unwrap();
        let l = GpuLayer::upload(d, &w, &b, 3, 4, kk * kk, kk, st, p, dil, 0).unwrap();
        let (xb, rb, ob) = (
            upload(&ctx, &x),
            upload(&ctx, &r),
            Buffer::new(d, os.len()).unwrap(),
        );
        let gepi = if res {
            GpuEpilogue::AddRelu(&rb)
        } else {
            GpuEpilogue::Relu
        };
        assert_eq!(k.conv2d(&mut cmds, &l, &xb, s, gepi, &ob).unwrap(), os);
        cmds.submit().unwrap();
        let e = rel(&ob.read_f32(0, os.len()).unwrap(), &want);
        assert!(e <= 1e-5, "conv2d k{kk} s{st} d{dil}: {e}");
    }

    // 3D conv, strides 1 and 2.
    let s = Shape3d::new(3, 6, 7, 10);
    let x = random(s.len(), 5);
    for st in [1, 2] {
        let w = random(5 * 3 * 27, 6);
        let b = random(5, 7);
        let c = Conv3d {
            weight: &w,
            bias: &b,
            in_channels: 3,
            out_channels: 5,
            kernel: 3,
            stride: st,
            padding: 1,
        };
        let os = c.output_shape(s).unwrap();
        let mut want = vec![0f32; os.len()];
        c.run(&x, s, Epilogue::Relu, 0, &mut want).unwrap();
        let l = GpuLayer::upload(d, &w, &b, 3, 5, 27, 3, st, 1, 1, 0).unwrap();
        let (xb, ob) = (upload(&ctx, &x), Buffer::new(d, os.len()).unwrap());
        k.conv3d(&mut cmds, &l, &xb, s, GpuEpilogue::Relu, &ob)
            .unwrap();
        cmds.submit().unwrap();
        let e = rel(&ob.read_f32(0, os.len()).unwrap(), &want);
        assert!(e <= 1e-5, "conv3d stride {st}: {e}");
    }

    // 3D deconv with a skip.
    let s = Shape3d::new(4, 3, 4, 5);
    let x = random(s.len(), 8);
    let w = random(4 * 2 * 27, 9);
    let b = random(2, 10);
    let c = Deconv3d {
        weight: &w,
        bias: &b,
        in_channels: 4,
        out_channels: 2,
        kernel: 3,
        stride: 2,
        padding: 1,
        output_padding: 1,
    };
    let os = c.output_shape(s).unwrap();
    let r = random(os.len(), 11);
    let mut want = vec![0f32; os.len()];
    c.run(&x, s, Epilogue::AddRelu(&r), 0, &mut want).unwrap();
    let l = GpuLayer::upload(d, &w, &b, 4, 2, 27, 3, 2, 1, 1, 1).unwrap();
    let (xb, rb, ob) = (
        upload(&ctx, &x),
        upload(&ctx, &r),
        Buffer::new(d, os.len()).unwrap(),
    );
    k.deconv3d(&mut cmds, &l, &xb, s, GpuEpilogue::AddRelu(&rb), &ob)
        .unwrap();
    cmds.submit().unwrap();
    let e = rel(&ob.read_f32(0, os.len()).unwrap(), &want);
    assert!(e <= 1e-5, "deconv3d: {e}");

    // Feature sweep of one sphere (NaN entries, coordinates past the edges).
    let fs = Shape2d::new(3, 9, 11);
    let f = random(fs.len(), 12);
    let rays = 200;
    let mut table = random(2 * rays, 13);
    for (i, t) in table.iter_mut().enumerate() {
        *t = (*t + 0.55) * if i % 2 == 0 { 22.0 } else { 18.0 };
    }
    table[10] = f32::NAN;
    let mut want = vec![0f32; fs.channels * rays];
    sweep_sphere(&f, fs, &table, &mut want).unwrap();
    // The sphere at an offset in a larger table.
    let mut big = vec![0f32; 6];
    big.extend(&table);
    let (fb, tb, ob) = (
        upload(&ctx, &f),
        upload(&ctx, &big),
        Buffer::new(d, want.len()).unwrap(),
    );
    k.sweep_sphere(&mut cmds, &fb, fs, &tb, 6, rays, &ob)
        .unwrap();
    cmds.submit().unwrap();
    let e = rel(&ob.read_f32(0, want.len()).unwrap(), &want);
    assert!(e <= 1e-5, "feature sweep: {e}");
}

#[test]
fn vulkan_network_matches_the_cpu_and_the_pytorch_fixture() {
    if !fixture_path().is_file() {
        skip("network fixture training/fixtures/nn_fixture.safetensors missing");
        return;
    }
    if vulkan().is_none() {
        return;
    }
    let fx = NetFixture::read().unwrap();
    let gpu = GpuNet::new(&fx.weights, None).unwrap();
    let mut got: BTreeMap<String, Vec<f32>> = BTreeMap::new();
    let mut obs = |name: &str, v: &[f32]| {
        got.insert(name.to_owned(), v.to_vec());
    };
    let g = gpu.forward(&fx.input(), Some(&mut obs)).unwrap();
    let c = forward(&fx.weights, &fx.input(), |_, _| {}).unwrap();
    let e = rel(&g.index, &c.index);
    assert!(e <= 1e-3, "index, vulkan vs cpu: {e}");
    let e = rel(&g.confidence, &c.confidence);
    assert!(e <= 1e-3, "confidence, vulkan vs cpu: {e}");
    let mut checked = 0;
    for name in fx
        .file
        .tensors()
        .keys()
        .filter_map(|k| k.strip_prefix("stage."))
    {
        let (want, stride) = fx.stage(name).unwrap();
        let mine = got.get(name).unwrap_or_else(|| panic!("no stage {name}"));
        let e = relative_error(mine, &want, stride);
        eprintln!("vulkan stage {name:12} relative error {e:.2e} vs PyTorch");
        assert!(e <= 1e-3, "stage {name}: {e}");
        checked += 1;
    }
    assert_eq!(checked, 20);
}
