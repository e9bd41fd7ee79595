// First step of the local normalisation (twin of the first loop of
// core::sweep::normalize::local_normalize): the planes m·I, m·I², m of one
// camera's image, interleaved as one vec4 (m·I, m·I², m, 0) per pixel.
#version 450
layout(local_size_x = 64) in;

layout(std430, binding = 0) readonly buffer Img { uint img[]; };   // 4 pixels per word
layout(std430, binding = 1) readonly buffer Mask { uint mask[]; }; // 4 pixels per word
layout(std430, binding = 2) writeonly buffer Planes { vec4 planes[]; };

layout(push_constant) uniform Push {
    uint pixels;
} pc;

void main() {
    uint p = gl_GlobalInvocationID.y * gl_NumWorkGroups.x * 64u + gl_GlobalInvocationID.x;
    if (p >= pc.pixels) {
        return;
    }
    uint sh = (p & 3u) * 8u;
    float m = ((mask[p >> 2] >> sh) & 255u) != 0u ? 1.0 : 0.0;
    float v = float((img[p >> 2] >> sh) & 255u) * m;
    planes[p] = vec4(v, v * v, m, 0.0);
}
