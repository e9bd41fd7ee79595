// (I − mean)/std over the mask, 0 elsewhere (twin of
// core::sweep::normalize::normalize_image).
#version 450
layout(local_size_x = 64) in;

layout(std430, binding = 0) readonly buffer Img { uint img[]; };
layout(std430, binding = 1) readonly buffer Mask { uint mask[]; };
layout(std430, binding = 2) readonly buffer Stats { float stats[]; };
layout(std430, binding = 3) writeonly buffer Out { float outv[]; };

layout(push_constant) uniform Push {
    uint pixels;
    uint camera;
} pc;

void main() {
    uint p = gl_GlobalInvocationID.y * gl_NumWorkGroups.x * 64u + gl_GlobalInvocationID.x;
    if (p >= pc.pixels) {
        return;
    }
    uint sh = (p & 3u) * 8u;
    uint m = (mask[p >> 2] >> sh) & 255u;
    float mean = stats[4u * pc.camera];
    float inv = 1.0 / stats[4u * pc.camera + 1u];
    float v = float((img[p >> 2] >> sh) & 255u);
    outv[p] = m != 0u ? (v - mean) * inv : 0.0;
}
