// Mean and standard deviation of one camera's grey image over its mask
// (twin of core::sweep::normalize::image_stats). One workgroup.
#version 450
layout(local_size_x = 256) in;

layout(std430, binding = 0) readonly buffer Img { uint img[]; };   // 4 pixels per word
layout(std430, binding = 1) readonly buffer Mask { uint mask[]; }; // 4 pixels per word
layout(std430, binding = 2) buffer Stats { float stats[]; };       // 4 floats per camera

layout(push_constant) uniform Push {
    uint pixels;
    uint camera;
    float min_std;
} pc;

shared float s1[256];
shared float s2[256];
shared float sn[256];

void main() {
    uint lid = gl_LocalInvocationID.x;
    float a = 0.0;
    float b = 0.0;
    float n = 0.0;
    for (uint p = lid; p < pc.pixels; p += 256u) {
        uint sh = (p & 3u) * 8u;
        uint m = (mask[p >> 2] >> sh) & 255u;
        if (m != 0u) {
            float v = float((img[p >> 2] >> sh) & 255u);
            a += v;
            b += v * v;
            n += 1.0;
        }
    }
    s1[lid] = a;
    s2[lid] = b;
    sn[lid] = n;
    barrier();
    for (uint st = 128u; st > 0u; st >>= 1) {
        if (lid < st) {
            s1[lid] += s1[lid + st];
            s2[lid] += s2[lid + st];
            sn[lid] += sn[lid + st];
        }
        barrier();
    }
    if (lid == 0u) {
        float cnt = sn[0];
        float mean = cnt > 0.0 ? s1[0] / cnt : 0.0;
        float var = cnt > 0.0 ? max(s2[0] / cnt - mean * mean, 0.0) : 0.0;
        stats[4u * pc.camera + 0u] = mean;
        stats[4u * pc.camera + 1u] = max(sqrt(var), pc.min_std);
        stats[4u * pc.camera + 2u] = cnt;
        stats[4u * pc.camera + 3u] = 0.0;
    }
}
