// One direction of the [1, 2, 1]/4 blur of a normalised image (twin of
// core::sweep::normalize::binomial_blur): along rows (vertical = 0) or
// columns (vertical = 1), the border pixel repeated, no wrap, summed as
// (v[−1] + 2·v[0] + v[+1]) · 0.25.
#version 450
layout(local_size_x = 64) in;

layout(std430, binding = 0) readonly buffer In { float inv[]; };
layout(std430, binding = 1) writeonly buffer Out { float outv[]; };

layout(push_constant) uniform Push {
    uint width;
    uint height;
    uint vertical;
} pc;

void main() {
    uint p = gl_GlobalInvocationID.y * gl_NumWorkGroups.x * 64u + gl_GlobalInvocationID.x;
    if (p >= pc.width * pc.height) {
        return;
    }
    uint x = p % pc.width;
    uint y = p / pc.width;
    uint a;
    uint b;
    if (pc.vertical == 0u) {
        a = y * pc.width + (x > 0u ? x - 1u : 0u);
        b = y * pc.width + min(x + 1u, pc.width - 1u);
    } else {
        a = (y > 0u ? y - 1u : 0u) * pc.width + x;
        b = min(y + 1u, pc.height - 1u) * pc.width + x;
    }
    outv[p] = (inv[a] + 2.0 * inv[p] + inv[b]) * 0.25;
}
