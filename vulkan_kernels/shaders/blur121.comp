// One pass of the [1, 2, 1]/4 blur of a normalised image (twin of one pass
// of core::sweep::normalize::binomial_blur): along rows, then along
// columns, the border pixel repeated, no wrap. One invocation slides down
// one column: the row-blurred values t(r) = (v[x−1] + 2·v[x] + v[x+1])·0.25
// of rows y−1 and y stay in registers, so each output costs the three
// loads of row y+1, and is (t(y−1) + 2·t(y) + t(y+1))·0.25: the CPU's two
// steps and their order of sums.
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
    uint x = gl_GlobalInvocationID.y * gl_NumWorkGroups.x * 64u + gl_GlobalInvocationID.x;
    uint w = pc.width;
    uint h = pc.height;
    if (x >= w) {
        return;
    }
    uint a = x > 0u ? x - 1u : 0u;
    uint b = min(x + 1u, w - 1u);
    float tp = row_blur(0u, a, x, b); // t(y − 1), row 0 repeated above
    float tc = tp;                    // t(y)
    for (uint y = 0u; y < h; ++y) {
        float tn = row_blur(min(y + 1u, h - 1u) * w, a, x, b);
        outv[y * w + x] = (tp + 2.0 * tc + tn) * 0.25;
        tp = tc;
        tc = tn;
    }
}
