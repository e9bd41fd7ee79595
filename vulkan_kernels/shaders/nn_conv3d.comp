// 3D convolution of a C×D×H×W volume with bias and epilogue (twin of
// core::nn::conv3d::Conv3d::run): one invocation per output entry,
// accumulated over input channels and taps in the CPU's order. Tensors
// larger than a buffer's range come in slices: this dispatch reads input
// channels c0 .. c0 + cin of cin_all (one buffer of whole channels) and
// writes the `count` output entries from flat index p0 (one buffer); with
// mode bit 4 it adds to what an earlier dispatch left there (the sum goes
// on in the same order), and the epilogue runs on the last input slice.
#version 450
layout(local_size_x = 64) in;

layout(std430, binding = 0) readonly buffer In { float x[]; };
layout(std430, binding = 1) readonly buffer W { float w[]; };
layout(std430, binding = 2) readonly buffer B { float b[]; };
layout(std430, binding = 3) readonly buffer R { float r[]; };
layout(std430, binding = 4) buffer Out { float y[]; };

layout(push_constant) uniform Push {
    uint cin; uint id; uint ih; uint iw;
    uint cout; uint od; uint oh; uint ow;
    uint k; uint stride; uint pad;
    uint mode; // 0 identity, 1 ReLU, 2 residual + ReLU; | 4: accumulate
    uint c0; uint cin_all; uint p0; uint count;
} pc;

void main() {
    uint p = gl_GlobalInvocationID.y * gl_NumWorkGroups.x * 64u + gl_GlobalInvocationID.x;
    uint chan = pc.od * pc.oh * pc.ow;
    if (p >= pc.count) {
        return;
    }
    uint o = (pc.p0 + p) / chan;
    uint rem = (pc.p0 + p) % chan;
    uint oz = rem / (pc.oh * pc.ow);
    uint oy = (rem / pc.ow) % pc.oh;
    uint ox = rem % pc.ow;
    float acc = (pc.mode & 4u) != 0u ? y[p] : b[o];
    uint taps = pc.k * pc.k * pc.k;
    for (uint c = 0u; c < pc.cin; ++c) {
        uint wb = (o * pc.cin_all + pc.c0 + c) * taps;
        uint xb = c * pc.id * pc.ih * pc.iw;
        for (uint t = 0u; t < pc.k; ++t) {
            int iz = int(oz * pc.stride + t) - int(pc.pad);
            if (iz < 0 || iz >= int(pc.id)) {
                continue;
            }
            for (uint u = 0u; u < pc.k; ++u) {
                int iy = int(oy * pc.stride + u) - int(pc.pad);
                if (iy < 0 || iy >= int(pc.ih)) {
                    continue;
                }
                uint rb = xb + (uint(iz) * pc.ih + uint(iy)) * pc.iw;
                for (uint v = 0u; v < pc.k; ++v) {
                    int ix = int(ox * pc.stride + v) - int(pc.pad);
                    if (ix < 0 || ix >= int(pc.iw)) {
                        continue;
                    }
                    acc += w[wb + (t * pc.k + u) * pc.k + v] * x[rb + uint(ix)];
                }
            }
        }
    }
    uint epilogue = pc.mode & 3u;
    if (epilogue == 2u) {
        acc = max(acc + r[p], 0.0);
    } else if (epilogue == 1u) {
        acc = max(acc, 0.0);
    }
    y[p] = acc;
}
