// Vertical box mean, the window shrinking at the top and bottom rows (twin
// of core::sweep::cost::box_filter_y).
#version 450
layout(local_size_x = 64) in;

layout(std430, binding = 0) readonly buffer In { float inv[]; };
layout(std430, binding = 1) writeonly buffer Out { float outv[]; };

layout(push_constant) uniform Push {
    uint width;
    uint height;
    uint total;
    uint radius;
} pc;

void main() {
    uint i = gl_GlobalInvocationID.y * gl_NumWorkGroups.x * 64u + gl_GlobalInvocationID.x;
    if (i >= pc.total) {
        return;
    }
    uint x = i % pc.width;
    uint y = (i / pc.width) % pc.height;
    uint base = i - (y * pc.width + x);
    uint y0 = y >= pc.radius ? y - pc.radius : 0u;
    uint y1 = min(y + pc.radius, pc.height - 1u);
    float acc = 0.0;
    for (uint yy = y0; yy <= y1; ++yy) {
        acc += inv[base + yy * pc.width + x];
    }
    outv[i] = acc * (1.0 / float(y1 - y0 + 1u));
}
