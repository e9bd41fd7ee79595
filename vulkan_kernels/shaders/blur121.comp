// One pass of the [1, 2, 1]/4 blur of a normalised image (twin of one pass
// of core::sweep::normalize::binomial_blur): along rows, then along
// columns, the border pixel repeated, no wrap. Each output recomputes the
// three row-blurred values it needs, (v[x−1] + 2·v[x] + v[x+1])·0.25 at
// rows y−1, y, y+1, and sums them as (t[−1] + 2·t[0] + t[+1])·0.25: the
// CPU's two steps and their order of sums, in one kernel.
#version 450
layout(local_size_x = 64) in;

layout(binding = 0) uniform samplerBuffer inv; // r32f texel view
layout(std430, binding = 1) writeonly buffer Out { float outv[]; };

layout(push_constant) uniform Push {
    uint width;
    uint height;
} pc;

float row_blur(uint r, uint a, uint x, uint b) {
    return (texelFetch(inv, int(r + a)).x + 2.0 * texelFetch(inv, int(r + x)).x
            + texelFetch(inv, int(r + b)).x) * 0.25;
}

void main() {
    uint p = gl_GlobalInvocationID.y * gl_NumWorkGroups.x * 64u + gl_GlobalInvocationID.x;
    uint w = pc.width;
    if (p >= w * pc.height) {
        return;
    }
    uint x = p % w;
    uint y = p / w;
    uint a = x > 0u ? x - 1u : 0u;
    uint b = min(x + 1u, w - 1u);
    uint u = (y > 0u ? y - 1u : 0u) * w;
    uint d = min(y + 1u, pc.height - 1u) * w;
    float tu = row_blur(u, a, x, b);
    float tc = row_blur(y * w, a, x, b);
    float td = row_blur(d, a, x, b);
    outv[p] = (tu + 2.0 * tc + td) * 0.25;
}
