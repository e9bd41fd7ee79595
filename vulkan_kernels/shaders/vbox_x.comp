// Horizontal box mean of the ray-major cost volume `[ray][hypothesis]`
// (NC vec4 per ray) with wrap-around in longitude (twin of
// core::sweep::cost::box_filter_x on each hypothesis slice).
#version 450
layout(local_size_x = 64) in;
layout(constant_id = 0) const uint NC = 48;

layout(std430, binding = 0) readonly buffer In { vec4 inv[]; };
layout(std430, binding = 1) writeonly buffer Out { vec4 outv[]; };

layout(push_constant) uniform Push {
    uint width;
    uint total; // vec4 entries
    uint radius;
} pc;

void main() {
    uint i = gl_GlobalInvocationID.y * gl_NumWorkGroups.x * 64u + gl_GlobalInvocationID.x;
    if (i >= pc.total) {
        return;
    }
    uint j = i % NC;
    uint ray = i / NC;
    uint x = ray % pc.width;
    uint row = ray - x;
    vec4 s = vec4(0.0);
    for (uint d = 0u; d <= 2u * pc.radius; ++d) {
        s += inv[(row + (x + pc.width + d - pc.radius) % pc.width) * NC + j];
    }
    outv[i] = s * (1.0 / float(2u * pc.radius + 1u));
}
