// 2D convolution of a C×H×W map with bias and epilogue (twin of
// core::nn::conv2d::Conv2d::run): one invocation per output entry,
// accumulated over input channels and taps in the CPU's order. The output
// may be written with a channel stride (the sweep's transfer conv writes
// one sphere of a camera straight into the concatenated volume), and from
// output channel o0 of the layer on (a slice of that volume).
#version 450
layout(local_size_x = 64) in;

layout(std430, binding = 0) readonly buffer In { float x[]; };
layout(std430, binding = 1) readonly buffer W { float w[]; };
layout(std430, binding = 2) readonly buffer B { float b[]; };
layout(std430, binding = 3) readonly buffer R { float r[]; };
layout(std430, binding = 4) writeonly buffer Out { float y[]; };

layout(push_constant) uniform Push {
    uint cin; uint ih; uint iw;
    uint cout; uint oh; uint ow;
    uint k; uint stride; uint pad; uint dil;
    uint mode; // 0 identity, 1 ReLU, 2 residual + ReLU
    uint out_offset; // output channel o, entry e at out_offset + o·out_cstride + e
    uint out_cstride;
    uint o0; // the first output channel of the layer this dispatch writes
} pc;

void main() {
    uint p = gl_GlobalInvocationID.y * gl_NumWorkGroups.x * 64u + gl_GlobalInvocationID.x;
    uint plane = pc.oh * pc.ow;
    if (p >= pc.cout * plane) {
        return;
    }
    uint o = p / plane;
    uint oy = (p % plane) / pc.ow;
    uint ox = p % pc.ow;
    float acc = b[pc.o0 + o];
    uint taps = pc.k * pc.k;
    for (uint c = 0u; c < pc.cin; ++c) {
        uint wb = ((pc.o0 + o) * pc.cin + c) * taps;
        uint xb = c * pc.ih * pc.iw;
        for (uint u = 0u; u < pc.k; ++u) {
            int iy = int(oy * pc.stride + u * pc.dil) - int(pc.pad);
            if (iy < 0 || iy >= int(pc.ih)) {
                continue;
            }
            for (uint v = 0u; v < pc.k; ++v) {
                int ix = int(ox * pc.stride + v * pc.dil) - int(pc.pad);
                if (ix < 0 || ix >= int(pc.iw)) {
                    continue;
                }
                acc += w[wb + u * pc.k + v] * x[xb + uint(iy) * pc.iw + uint(ix)];
            }
        }
    }
    if (pc.mode == 2u) {
        acc = max(acc + r[p], 0.0);
    } else if (pc.mode == 1u) {
        acc = max(acc, 0.0);
    }
    y[pc.out_offset + o * pc.out_cstride + p % plane] = acc;
}
