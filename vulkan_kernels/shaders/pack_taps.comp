// The four bilinear taps of every cell of one camera's normalised image,
// with the clamping of core::sweep::warp::sample_bilinear: entry
// (fv + 1)·(w + 1) + (fu + 1), for fu ∈ [−1, w−1], fv ∈ [−1, h−1], holds
// (I(x0, y0), I(x1, y0), I(x0, y1), I(x1, y1)) with x0 = clamp(fu),
// x1 = clamp(fu + 1), y0 = clamp(fv), y1 = clamp(fv + 1), so that the warp
// reads one vec4 per sample.
#version 450
layout(local_size_x = 64) in;

layout(binding = 0) uniform samplerBuffer img; // r32f texel view
layout(std430, binding = 1) writeonly buffer Taps { vec4 taps[]; };

layout(push_constant) uniform Push {
    uint width;
    uint height;
} pc;

void main() {
    uint q = gl_GlobalInvocationID.y * gl_NumWorkGroups.x * 64u + gl_GlobalInvocationID.x;
    uint w1 = pc.width + 1u;
    if (q >= w1 * (pc.height + 1u)) {
        return;
    }
    int fu = int(q % w1) - 1;
    int fv = int(q / w1) - 1;
    int wm = int(pc.width) - 1;
    int hm = int(pc.height) - 1;
    uint x0 = uint(clamp(fu, 0, wm));
    uint x1 = uint(clamp(fu + 1, 0, wm));
    uint r0 = uint(clamp(fv, 0, hm)) * pc.width;
    uint r1 = uint(clamp(fv + 1, 0, hm)) * pc.width;
    taps[q] = vec4(texelFetch(img, int(r0 + x0)).x, texelFetch(img, int(r0 + x1)).x,
                   texelFetch(img, int(r1 + x0)).x, texelFetch(img, int(r1 + x1)).x);
}
