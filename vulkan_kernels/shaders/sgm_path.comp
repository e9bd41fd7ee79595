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
// MODE (specialization constant) 0: add L_r into the aggregate; 1: the
// first path, store L_r (the aggregate is not read); 2: the last path with
// the regression fused in (twin of core::sweep::regression::regress_rows,
// as regress.comp): the aggregate plus L_r stays in registers, the
// subgroup computes the ray's soft-argmin index and entropy confidence and
// lane 0 writes them; the aggregate is not written. The sums over
// hypotheses run per lane in order, then across the lanes
// (subgroupAdd): the CPU's order up to float rounding.
#version 450
#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_arithmetic : require
#extension GL_KHR_shader_subgroup_shuffle_relative : require
#extension GL_KHR_shader_subgroup_vote : require
#extension GL_EXT_control_flow_attributes : require
layout(local_size_x = 8) in;
layout(constant_id = 0) const uint K = 6;  // vec4 of hypotheses per lane, 1 … 8
layout(constant_id = 1) const uint MODE = 0; // 0 add, 1 first path, 2 last path + regression
const uint NCP = 8u * K;                   // vec4 per ray

// Reads go through texel views (on lavapipe a texel fetch is a plain gather;
// a storage-buffer load is a per-lane loop with bounds-check branches).
layout(binding = 0) uniform samplerBuffer cost;
layout(std430, binding = 1) writeonly buffer Agg { vec4 agg[]; };
layout(binding = 2) uniform samplerBuffer agg_in; // the same buffer as Agg
// Edge-aware SGM: the guide image (edge_guide.comp), read when edge_alpha > 0.
layout(std430, binding = 3) readonly buffer Guide { float guide[]; };
// MODE 2: the maps.
layout(std430, binding = 4) writeonly buffer Index { float index_out[]; };
layout(std430, binding = 5) writeonly buffer Conf { float conf_out[]; };

layout(push_constant) uniform Push {
    uint width;
    uint height;
    int dx;
    int dy;
    uint warmup;
    float p1;
    float p2;
    float edge_alpha; // edge-aware jump penalty: max(p1, p2 / (1 + α|G(p) − G(q)|))
    // MODE 2: the regression's parameters.
    uint count;       // real hypotheses
    float inv_t;      // 1 / temperature
    float ln_n;       // ln(count)
    uint window;      // half-width of the expectation window (0 = all)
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
        if (MODE != 1u) {                                     \
            A##k = texelFetch(agg_in, int(base + uint(k)));   \
        }                                                     \
    }

#define STORE(k, kn)                                          \
    if (K > uint(k)) {                                        \
        agg[base + uint(k)] = MODE == 1u ? L##k : A##k + L##k; \
    }

// MODE 2, regression pass 1: the lane's minimum over its real hypotheses
// (first index among equal minima) and whether any is NaN.
#define RMIN(k, kn)                                               \
    if (K > uint(k)) {                                            \
        vec4 s = A##k + L##k;                                     \
        [[unroll]] for (uint c = 0u; c < 4u; ++c) {               \
            uint d = d0 + 4u * uint(k) + c;                       \
            if (d < pc.count) {                                   \
                bad = bad || isnan(s[c]);                         \
                if (s[c] < lm) {                                  \
                    lm = s[c];                                    \
                    lam = d;                                      \
                }                                                 \
            }                                                     \
        }                                                         \
    }

// MODE 2, regression pass 2: the lane's partial sums, in hypothesis order.
#define RSUM(k, kn)                                               \
    if (K > uint(k)) {                                            \
        vec4 e4 = (A##k + L##k - m) * pc.inv_t;                   \
        vec4 ex = exp(-e4);                                       \
        [[unroll]] for (uint c = 0u; c < 4u; ++c) {               \
            uint d = d0 + 4u * uint(k) + c;                       \
            if (d < pc.count) {                                   \
                z += ex[c];                                       \
                es += e4[c] * ex[c];                              \
                if (pc.window == 0u || abs(float(d) - am) <= win) { \
                    ws += float(d) * ex[c];                       \
                    zw += ex[c];                                  \
                }                                                 \
            }                                                     \
        }                                                         \
    }

// MODE 2: the ray's index and confidence from A + L (registers).
#define REGRESS()                                                 \
    {                                                             \
        float lm = inf;                                           \
        uint lam = 0xffffffffu;                                   \
        bool bad = false;                                         \
        EACH(RMIN)                                                \
        float m = subgroupMin(lm);                                \
        uint iam = subgroupMin(lm == m ? lam : 0xffffffffu);      \
        bad = subgroupAny(bad);                                   \
        float idx = uintBitsToFloat(0x7fc00000u);                 \
        float cf = 0.0;                                           \
        if (!(bad || isinf(m))) {                                 \
            float am = float(iam);                                \
            float win = float(pc.window);                         \
            float z = 0.0;                                        \
            float zw = 0.0;                                       \
            float ws = 0.0;                                       \
            float es = 0.0;                                       \
            EACH(RSUM)                                            \
            z = subgroupAdd(z);                                   \
            zw = subgroupAdd(zw);                                 \
            ws = subgroupAdd(ws);                                 \
            es = subgroupAdd(es);                                 \
            idx = ws / zw;                                        \
            float entropy = log(z) + es * (1.0 / z);              \
            cf = clamp(1.0 - entropy / pc.ln_n, 0.0, 1.0);        \
        }                                                         \
        if (lane == 0u) {                                         \
            index_out[ray] = idx;                                 \
            conf_out[ray] = cf;                                   \
        }                                                         \
    }

#define OUTPUT()                                                  \
    if (MODE == 2u) {                                             \
        REGRESS()                                                 \
    } else {                                                      \
        EACH(STORE)                                               \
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
    // MODE 2: the hypothesis of this lane's first component.
    uint d0 = 4u * K * lane;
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
            OUTPUT()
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
            OUTPUT()
        }
    }
}
