// The four bilinear taps of every cell of one camera's normalised image,
// with the clamping of core::sweep::warp::sample_bilinear: entry
// (fv + 1)·(w + 1) + (fu + 1), for fu ∈ [−1, w−1], fv ∈ [−1, h−1], holds
// (I(x0, y0), I(x1, y0), I(x0, y1), I(x1, y1)) with x0 = clamp(fu),
// x1 = clamp(fu + 1), y0 = clamp(fv), y1 = clamp(fv + 1), so that the warp
// reads one vec4 per sample. One invocation slides along one row of cells
// (fv): the x0 column of a cell is the x1 column of the previous one, so
// each cell costs two loads.
#version 450
layout(local_size_x = 64) in;

layout(binding = 0) uniform samplerBuffer img; // r32f texel view
layout(std430, binding = 1) writeonly buffer Taps { vec4 taps[]; };

layout(push_constant) uniform Push {
    uint width;
    uint height;
} pc;

void main() {
    uint row = gl_GlobalInvocationID.y * gl_NumWorkGroups.x * 64u + gl_GlobalInvocationID.x;
    if (row > pc.height) {
        return;
    }
    uint w = pc.width;
    uint w1 = w + 1u;
    int fv = int(row) - 1;
    int hm = int(pc.height) - 1;
    uint r0 = uint(clamp(fv, 0, hm)) * w;
    uint r1 = uint(clamp(fv + 1, 0, hm)) * w;
    // fu = −1: x0 = x1 = 0.
    float a0 = texelFetch(img, int(r0)).x;
    float a1 = texelFetch(img, int(r1)).x;
    uint q = row * w1;
    for (uint c = 0u; c < w1; ++c) {
        // Cell fu = c − 1: x1 = min(c, w − 1).
        uint x1 = min(c, w - 1u);
        float b0 = texelFetch(img, int(r0 + x1)).x;
        float b1 = texelFetch(img, int(r1 + x1)).x;
        taps[q + c] = vec4(a0, b0, a1, b1);
        a0 = b0;
        a1 = b1;
    }
}
