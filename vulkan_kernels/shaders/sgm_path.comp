// One SGM path direction (twin of core::sweep::sgm::aggregate_path), one
// workgroup of 8 invocations — one subgroup — per line, on the ray-major
// volume layout `[ray][hypothesis]` (`ray = y·W + x`, NCP = 8·K vec4 per
// ray, padding hypotheses hold +inf cost). Lane l keeps the hypotheses
// 4·K·l … 4·K·(l+1) − 1 of the line's L_r in registers (K vec4, written
// out per vec4: lavapipe handles arrays indexed in loops through memory);
// the neighbours across lanes come from subgroup shuffles and the minimum
// over all hypotheses from subgroupMin. A step reads the ray's cost (K
// texel fetches per lane) and adds L_r into the aggregate in place.
// The recursion's arithmetic and order are those of the CPU.
//
// first_path: store L_r instead of adding it (the aggregate starts at 0).
#version 450
#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_arithmetic : require
#extension GL_KHR_shader_subgroup_shuffle_relative : require
layout(local_size_x = 8) in;
layout(constant_id = 0) const uint K = 6;  // vec4 of hypotheses per lane, 1 … 8
const uint NCP = 8u * K;                   // vec4 per ray

// Reads go through texel views (on lavapipe a texel fetch is a plain gather;
// a storage-buffer load is a per-lane loop with bounds-check branches).
layout(binding = 0) uniform samplerBuffer cost;
layout(std430, binding = 1) writeonly buffer Agg { vec4 agg[]; };
layout(binding = 2) uniform samplerBuffer agg_in; // the same buffer as Agg
// Edge-aware SGM: the guide image (edge_guide.comp), read when edge_alpha > 0.
layout(std430, binding = 3) readonly buffer Guide { float guide[]; };

layout(push_constant) uniform Push {
    uint width;
    uint height;
    int dx;
    int dy;
    uint warmup;
    float p1;
    float p2;
    uint first_path;
    float edge_alpha; // edge-aware jump penalty: max(p1, p2 / (1 + α|G(p) − G(q)|))
} pc;

float hmin(vec4 v) { return min(min(v.x, v.y), min(v.z, v.w)); }

#define EACH(M) M(0, 1) M(1, 2) M(2, 3) M(3, 4) M(4, 5) M(5, 6) M(6, 7) M(7, 8)

#define DECL(k, kn) vec4 L##k = vec4(inf);

// First step: L = C.
#define FIRST(k, kn)                                          \
    if (K > uint(k)) {                                        \
        L##k = C##k;                                          \
        nm = min(nm, hmin(L##k));                             \
    }

// One step of vec4 k from the old L (L##kn still old, `prev` = old w of
// the vec4 below).
#define STEP(k, kn)                                           \
    if (K > uint(k)) {                                           \
        vec4 old = L##k;                                      \
        float upn = uint(kn) < K ? L##kn.x : nextx;              \
        vec4 up = vec4(old.yzw, upn);                         \
        vec4 pr = vec4(prev, old.xyz);                        \
        vec4 best = min(min(old, min(pr, up) + p1), mp);      \
        vec4 v = C##k + best - m;                             \
        prev = old.w;                                         \
        L##k = v;                                             \
        nm = min(nm, hmin(v));                                \
    }

// The step's inputs, fetched before its arithmetic (independent loads
// in flight together).
#define FETCH(k, kn)                                          \
    vec4 C##k = vec4(0.0);                                    \
    vec4 A##k = vec4(0.0);                                    \
    if (K > uint(k)) {                                        \
        C##k = texelFetch(cost, int(base + uint(k)));         \
        A##k = texelFetch(agg_in, int(base + uint(k)));       \
    }

#define STORE(k, kn)                                          \
    if (K > uint(k)) {                                        \
        agg[base + uint(k)] = first ? L##k : A##k + L##k;     \
    }

void main() {
    uint line = gl_WorkGroupID.y * gl_NumWorkGroups.x + gl_WorkGroupID.x;
    uint lane = gl_SubgroupInvocationID;
    float inf = uintBitsToFloat(0x7f800000u);
    int w = int(pc.width);
    bool horizontal = pc.dy == 0;
    uint warm = horizontal ? min(pc.warmup, pc.width) : 0u;
    uint steps = horizontal ? pc.width + warm : pc.height;
    if (line >= (horizontal ? pc.height : pc.width)) {
        return;
    }
    bool first = pc.first_path != 0u;
    // Position of step 0 and the per-step moves, without divisions:
    // horizontal lines start `warm` columns before column 0 (or W − 1) of
    // row `line` and accumulate from step `warm` on; the others start at
    // column `line` of the first row and move dx columns per row.
    int x;
    int y;
    int ystep;
    if (horizontal) {
        int s0 = -int(warm);
        x = pc.dx > 0 ? s0 : w - 1 - s0;
        x = ((x % w) + w) % w;
        y = int(line);
        ystep = 0;
    } else {
        x = int(line);
        y = pc.dy > 0 ? 0 : int(pc.height) - 1;
        ystep = pc.dy;
    }
    uint ray = uint(y) * pc.width + uint(x);
    uint base = ray * NCP + lane * K;
    EACH(DECL)
    vec4 L8 = vec4(inf); // never read (K ≤ 8)
    vec4 p1 = vec4(pc.p1);
    float nm = inf;
    {
        EACH(FETCH)
        EACH(FIRST)
        if (warm == 0u) {
            EACH(STORE)
        }
    }
    float minp = subgroupMin(nm);
    for (uint st = 1u; st < steps; ++st) {
        uint q = ray;
        x += pc.dx;
        x = x >= w ? x - w : (x < 0 ? x + w : x);
        y += ystep;
        ray = uint(y) * pc.width + uint(x);
        base = ray * NCP + lane * K;
        EACH(FETCH)
        float p2 = pc.p2;
        if (pc.edge_alpha > 0.0) {
            p2 = max(pc.p2 / (1.0 + pc.edge_alpha * abs(guide[ray] - guide[q])), pc.p1);
        }
        vec4 mp = vec4(minp + p2);
        vec4 m = vec4(minp);
        // Neighbours across lanes: the top of the lane below, the bottom
        // of the lane above (+inf beyond the hypotheses).
        float lastw = K > 7u ? L7.w : K > 6u ? L6.w : K > 5u ? L5.w : K > 4u ? L4.w
                    : K > 3u ? L3.w : K > 2u ? L2.w : K > 1u ? L1.w : L0.w;
        float prevw = subgroupShuffleUp(lastw, 1u);
        float nextx = subgroupShuffleDown(L0.x, 1u);
        float prev = lane == 0u ? inf : prevw;
        nextx = lane == 7u ? inf : nextx;
        nm = inf;
        EACH(STEP)
        minp = subgroupMin(nm);
        if (st >= warm) {
            EACH(STORE)
        }
    }
}
