// Pointwise matching cost: mean truncated |Ia − Ib| over the camera pairs
// that see the entry, invalid_cost below two cameras (twin of
// core::sweep::cost::pointwise_cost).
#version 450
layout(local_size_x = 64) in;

layout(std430, binding = 0) readonly buffer Warped { float warped[]; }; // [camera][entry]
layout(std430, binding = 1) writeonly buffer Cost { float cost[]; };

layout(push_constant) uniform Push {
    uint entries;
    uint cameras;
    float truncation;
    float invalid_cost;
    uint out_offset;
} pc;

void main() {
    uint i = gl_GlobalInvocationID.y * gl_NumWorkGroups.x * 64u + gl_GlobalInvocationID.x;
    if (i >= pc.entries) {
        return;
    }
    float v[8];
    for (uint k = 0u; k < 8u; ++k) {
        v[k] = k < pc.cameras ? warped[k * pc.entries + i] : 0.0;
    }
    float sum = 0.0;
    uint pairs = 0u;
    for (uint a = 0u; a < pc.cameras; ++a) {
        if (isnan(v[a])) {
            continue;
        }
        for (uint b = a + 1u; b < pc.cameras; ++b) {
            if (!isnan(v[b])) {
                sum += min(abs(v[a] - v[b]), pc.truncation);
                pairs += 1u;
            }
        }
    }
    cost[pc.out_offset + i] = pairs == 0u ? pc.invalid_cost : sum / float(pairs);
}
