// Last step of the local normalisation (twin of
// core::sweep::normalize::local_value): (I − μ)/max(σ, min_std) from the
// window means of m·I, m·I², m (one vec4 per pixel); 0 outside the mask.
#version 450
layout(local_size_x = 64) in;

layout(std430, binding = 0) readonly buffer Img { uint img[]; };
layout(std430, binding = 1) readonly buffer Mask { uint mask[]; };
layout(std430, binding = 2) readonly buffer Planes { vec4 planes[]; };
layout(std430, binding = 3) writeonly buffer Out { float outv[]; };

layout(push_constant) uniform Push {
    uint pixels;
    float min_std;
} pc;

void main() {
    uint p = gl_GlobalInvocationID.y * gl_NumWorkGroups.x * 64u + gl_GlobalInvocationID.x;
    if (p >= pc.pixels) {
        return;
    }
    uint sh = (p & 3u) * 8u;
    bool valid = ((mask[p >> 2] >> sh) & 255u) != 0u;
    vec4 b = planes[p];
    float bm = b.z;
    if (!valid || !(bm > 0.0)) {
        outv[p] = 0.0;
        return;
    }
    float v = float((img[p >> 2] >> sh) & 255u);
    float mean = b.x / bm;
    float var = max(b.y / bm - mean * mean, 0.0);
    outv[p] = (v - mean) / max(sqrt(var), pc.min_std);
}
