// Horizontal box mean with wrap-around in longitude (twin of
// core::sweep::cost::box_filter_x).
#version 450
layout(local_size_x = 64) in;

layout(std430, binding = 0) readonly buffer In { float inv[]; };
layout(std430, binding = 1) writeonly buffer Out { float outv[]; };

layout(push_constant) uniform Push {
    uint width;
    uint total;
    uint radius;
} pc;

void main() {
    uint i = gl_GlobalInvocationID.y * gl_NumWorkGroups.x * 64u + gl_GlobalInvocationID.x;
    if (i >= pc.total) {
        return;
    }
    uint x = i % pc.width;
    uint base = i - x;
    float s = 0.0;
    for (uint d = 0u; d <= 2u * pc.radius; ++d) {
        s += inv[base + (x + pc.width + d - pc.radius) % pc.width];
    }
    outv[i] = s * (1.0 / float(2u * pc.radius + 1u));
}
