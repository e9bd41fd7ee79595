// 3D transposed convolution (weights in × out × k³) with bias and epilogue
// (twin of core::nn::deconv3d::Deconv3d::run): one invocation per output
// entry gathering the inputs o = i·s − p + t, in the CPU's order. Sliced
// like nn_conv3d: input channels c0 .. c0 + cin of cin_all, `count` output
// entries from flat index p0, mode bit 4 to accumulate; `cout` is the
// layer's whole output channel count (the weights' second axis).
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

// The input index feeding output `o` through tap `t`, or -1.
int source(uint o, uint t, uint n) {
    int a = int(o + pc.pad) - int(t);
    if (a < 0 || a % int(pc.stride) != 0 || a / int(pc.stride) >= int(n)) {
        return -1;
    }
    return a / int(pc.stride);
}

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
        uint wb = ((pc.c0 + c) * pc.cout + o) * taps;
        uint xb = c * pc.id * pc.ih * pc.iw;
        for (uint t = 0u; t < pc.k; ++t) {
            int iz = source(oz, t, pc.id);
            if (iz < 0) {
                continue;
            }
            for (uint u = 0u; u < pc.k; ++u) {
                int iy = source(oy, u, pc.ih);
                if (iy < 0) {
                    continue;
                }
                uint rb = xb + (uint(iz) * pc.ih + uint(iy)) * pc.iw;
                for (uint v = 0u; v < pc.k; ++v) {
                    int ix = source(ox, v, pc.iw);
                    if (ix < 0) {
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
