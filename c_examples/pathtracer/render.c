/* The integrator: a unidirectional path tracer with next-event estimation and multiple
 * importance sampling (equation 6 of Gamboa et al. 2020), every surface shaded by liblayered.
 *
 * At each camera-path vertex:
 *   - light sample: a point on an emitter (chosen by area x luminance) or a cosine-distributed
 *     direction of the constant environment; its BSDF value from `layered_eval`, its BSDF density
 *     from `layered_pdf`, weighted by the power heuristic;
 *   - BSDF sample: `layered_sample` gives the next direction and the throughput factor
 *     f |cos| / p directly; when the ray then reaches an emitter, the emission is weighted with
 *     the sample's `pdf` against the light density of that point.
 * Paths end by Russian roulette after three bounces.
 *
 * Directions passed to the library are in the local shading frame (z = shading normal,
 * x = tangent from dpdu). Surfaces are two-sided: the frame is flipped to the side the ray comes
 * from. A library call that fails (non-OK status) counts as an error and contributes nothing;
 * the render carries on, and main() reports the count and exits with status 2.
 *
 * Every pixel sample owns a random stream keyed by (seed, pixel, sample index), and each library
 * call gets its seed from that stream, so the image is the same for any number of threads. Its
 * position in the pixel and every bounce's light and BSDF samples are stratified instead
 * (`Qmc` in pt.h: pairs of a shuffled, scrambled Sobol sequence). */
#define _POSIX_C_SOURCE 200809L
#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include <embree3/rtcore.h>

#include "pt.h"

#define PI_F 3.14159265358979f

typedef struct {
    const Scene *s;
    const Options *o;
    RTCScene rtc;
    double *accum; /* 3 doubles per pixel */
    int s0, s1;    /* sample indices of the current pass */
    vec3 cam_fwd, cam_right, cam_up;
    float tan_half;
    atomic_int next_row, rows_done;
    /* The last row of a pass signals `done` (under `mu`): the main thread waits for it with a
     * timeout for the progress bar, not by polling, so a short render ends when it is done. */
    pthread_mutex_t mu;
    pthread_cond_t done;
    atomic_uint_fast64_t lib_errors, nonfinite, paths;
    atomic_int first_err;
    uint32_t first_status;
    const char *first_call;
} Job;

typedef struct {
    vec3 p, ng, ns, t, b;
    float uv[2];
    uint32_t prim;
    const Material *m;
} Hit;

static double now_s(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void lib_error(Job *j, LayeredStatus st, const char *call) {
    if (atomic_fetch_add(&j->lib_errors, 1) == 0) {
        j->first_status = (uint32_t)st;
        j->first_call = call;
        atomic_store(&j->first_err, 1);
        fprintf(stderr, "\npathtracer: error: %s returned %s; counting further failures and "
                        "shading them black\n", call, layered_status_str((uint32_t)st));
    }
}

/* ---- rays ----------------------------------------------------------------------------------- */

static int intersect(const Job *j, vec3 org, vec3 dir, float *t, uint32_t *prim, float *bu,
                     float *bv) {
    struct RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    struct RTCRayHit rh;
    memset(&rh, 0, sizeof rh);
    rh.ray.org_x = org.x;
    rh.ray.org_y = org.y;
    rh.ray.org_z = org.z;
    rh.ray.dir_x = dir.x;
    rh.ray.dir_y = dir.y;
    rh.ray.dir_z = dir.z;
    rh.ray.tnear = 0.0f;
    rh.ray.tfar = INFINITY;
    rh.ray.mask = 0xffffffffu;
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(j->rtc, &ctx, &rh);
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return 0;
    *t = rh.ray.tfar;
    *prim = rh.hit.primID;
    *bu = rh.hit.u;
    *bv = rh.hit.v;
    return 1;
}

static int occluded(const Job *j, vec3 org, vec3 dir, float tfar) {
    struct RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    struct RTCRay r;
    memset(&r, 0, sizeof r);
    r.org_x = org.x;
    r.org_y = org.y;
    r.org_z = org.z;
    r.dir_x = dir.x;
    r.dir_y = dir.y;
    r.dir_z = dir.z;
    r.tnear = 0.0f;
    r.tfar = tfar;
    r.mask = 0xffffffffu;
    rtcOccluded1(j->rtc, &ctx, &r);
    return r.tfar == -INFINITY;
}

static void build_frame(Hit *h, vec3 dpdu) {
    vec3 t = vsub(dpdu, vscale(h->ns, vdot(h->ns, dpdu)));
    float l = vlen(t);
    if (!(l > 1e-8f) || !isfinite(l)) {
        /* no usable dpdu: any tangent (Duff et al. 2017) */
        vec3 n = h->ns;
        float sign = copysignf(1.0f, n.z);
        float a = -1.0f / (sign + n.z), b = n.x * n.y * a;
        t = v3(1.0f + sign * n.x * n.x * a, sign * b, -sign * n.x);
    } else {
        t = vscale(t, 1.0f / l);
    }
    h->t = t;
    h->b = vcross(h->ns, t);
}

static vec3 to_local(const Hit *h, vec3 v) { return v3(vdot(v, h->t), vdot(v, h->b), vdot(v, h->ns)); }
static vec3 to_world(const Hit *h, vec3 v) {
    return vadd(vadd(vscale(h->t, v.x), vscale(h->b, v.y)), vscale(h->ns, v.z));
}

/* Fills the hit record; `dir` is the incoming ray direction (for two-sided face forwarding). */
static void shade_hit(const Scene *s, uint32_t prim, float bu, float bv, vec3 dir, Hit *h) {
    const Tri *tr = &s->tris[prim];
    vec3 p0 = load3(&s->pos[3 * tr->v[0]]), p1 = load3(&s->pos[3 * tr->v[1]]),
         p2 = load3(&s->pos[3 * tr->v[2]]);
    float b0 = 1.0f - bu - bv;
    vec3 e1 = vsub(p1, p0), e2 = vsub(p2, p0);
    h->prim = prim;
    h->m = &s->mats[tr->mat];
    h->p = vadd(vadd(vscale(p0, b0), vscale(p1, bu)), vscale(p2, bv));
    h->ng = vnorm(vcross(e1, e2));
    vec3 dpdu = e1;
    h->uv[0] = h->uv[1] = 0.0f;
    if (tr->t[0] >= 0 && tr->t[1] >= 0 && tr->t[2] >= 0) {
        const float *t0 = &s->uv[2 * tr->t[0]], *t1 = &s->uv[2 * tr->t[1]], *t2 = &s->uv[2 * tr->t[2]];
        h->uv[0] = b0 * t0[0] + bu * t1[0] + bv * t2[0];
        h->uv[1] = b0 * t0[1] + bu * t1[1] + bv * t2[1];
        float du1 = t1[0] - t0[0], dv1 = t1[1] - t0[1], du2 = t2[0] - t0[0], dv2 = t2[1] - t0[1];
        float det = du1 * dv2 - dv1 * du2;
        if (fabsf(det) > 1e-12f) dpdu = vscale(vsub(vscale(e1, dv2), vscale(e2, dv1)), 1.0f / det);
    }
    h->ns = h->ng;
    if (tr->n[0] >= 0 && tr->n[1] >= 0 && tr->n[2] >= 0) {
        vec3 n = vadd(vadd(vscale(load3(&s->nrm[3 * tr->n[0]]), b0),
                           vscale(load3(&s->nrm[3 * tr->n[1]]), bu)),
                      vscale(load3(&s->nrm[3 * tr->n[2]]), bv));
        float l = vlen(n);
        if (l > 1e-12f && isfinite(l)) h->ns = vscale(n, 1.0f / l);
    }
    if (vdot(h->ng, dir) > 0.0f) h->ng = vscale(h->ng, -1.0f);
    if (vdot(h->ns, h->ng) < 0.0f) h->ns = vscale(h->ns, -1.0f);
    /* The viewer must be above the shading surface: else shade with the geometric normal. */
    if (vdot(h->ns, dir) > -1e-4f) h->ns = h->ng;
    build_frame(h, dpdu);
}

/* ---- BSDF: liblayered, or the host's Lambertian preview ------------------------------------- */

static LayeredShadingPoint shading_point(const Hit *h) {
    LayeredShadingPoint sp;
    sp.uv[0] = h->uv[0];
    sp.uv[1] = h->uv[1];
    sp.position[0] = h->p.x;
    sp.position[1] = h->p.y;
    sp.position[2] = h->p.z;
    sp.normal[0] = h->ns.x;
    sp.normal[1] = h->ns.y;
    sp.normal[2] = h->ns.z;
    sp.tangent[0] = h->t.x;
    sp.tangent[1] = h->t.y;
    sp.tangent[2] = h->t.z;
    sp.primitive_id = h->prim;
    return sp;
}

static vec3 lambert_albedo(const Job *j, const Hit *h, const LayeredShadingPoint *sp) {
    const Material *m = h->m;
    if (m->map_kd < 0) return m->kd;
    LayeredTextureQuery q;
    memset(&q, 0, sizeof q);
    q.texture = m->map_kd + 1; /* library texture ids start at 1 */
    q.uv[0] = sp->uv[0];
    q.uv[1] = sp->uv[1];
    float out[4];
    texture_callback((void *)j->s, &q, out);
    return v3(out[0], out[1], out[2]);
}

static vec3 cosine_sample(float u1, float u2) {
    float r = sqrtf(u1), phi = 2.0f * PI_F * u2;
    return v3(r * cosf(phi), r * sinf(phi), sqrtf(fmaxf(0.0f, 1.0f - u1)));
}

/* The queries below go to `lb`, the hit's material resolved once at the hit (textures looked up
 * and the descriptor checked once for the three of them). */

/* f(wi, wo) without the cosine. */
static vec3 bsdf_eval(Job *j, const Hit *h, const LayeredShadingPoint *sp, const LayeredBsdf *lb,
                      vec3 wi, vec3 wo, uint64_t seed) {
    if (j->o->lambert) {
        if (wi.z <= 0 || wo.z <= 0) return v3(0, 0, 0);
        return vscale(lambert_albedo(j, h, sp), 1.0f / PI_F);
    }
    float a[3] = {wi.x, wi.y, wi.z}, b[3] = {wo.x, wo.y, wo.z}, f[3] = {0, 0, 0};
    LayeredStatus st = layered_bsdf_eval(lb, a, b, seed, f);
    if (st != LAYERED_STATUS_OK) {
        lib_error(j, st, "layered_bsdf_eval");
        return v3(0, 0, 0);
    }
    return v3(f[0], f[1], f[2]);
}

/* Density of sampling `wo` from `wi` (solid angle), for the MIS weights. */
static float bsdf_pdf(Job *j, const LayeredBsdf *lb, vec3 wi, vec3 wo, uint64_t seed) {
    if (j->o->lambert) return wo.z > 0 && wi.z > 0 ? wo.z / PI_F : 0.0f;
    float a[3] = {wi.x, wi.y, wi.z}, b[3] = {wo.x, wo.y, wo.z}, pdf = 0.0f;
    LayeredStatus st = layered_bsdf_pdf(lb, a, b, seed, &pdf);
    if (st != LAYERED_STATUS_OK) {
        lib_error(j, st, "layered_bsdf_pdf");
        return 0.0f;
    }
    return pdf;
}

/* Samples a direction from `wi`; 0 when there is none (absorbed). */
/* `u`: the sampler's first three uniforms (stratified by the caller). */
static int bsdf_sample(Job *j, const Hit *h, const LayeredShadingPoint *sp, const LayeredBsdf *lb,
                       vec3 wi, Rng *rng, const float u[3], vec3 *wo, vec3 *weight, float *pdf) {
    if (j->o->lambert) {
        *wo = cosine_sample(u[0], u[1]);
        *weight = lambert_albedo(j, h, sp);
        *pdf = wo->z / PI_F;
        return wi.z > 0 && wo->z > 0;
    }
    float a[3] = {wi.x, wi.y, wi.z};
    LayeredSample smp;
    memset(&smp, 0, sizeof smp);
    LayeredStatus st = layered_bsdf_sample_ex(lb, a, rng_u64(rng), u, &smp);
    if (st != LAYERED_STATUS_OK) {
        lib_error(j, st, "layered_bsdf_sample");
        return 0;
    }
    if (smp.flags == 0) return 0;
    *wo = v3(smp.wo[0], smp.wo[1], smp.wo[2]);
    *weight = v3(smp.weight[0], smp.weight[1], smp.weight[2]);
    *pdf = smp.pdf;
    return 1;
}

static float power_heuristic(float a, float b) {
    if (!(a > 0.0f)) return 0.0f;
    if (isinf(a)) return 1.0f;
    float a2 = a * a, b2 = b * b;
    if (isinf(a2)) return isinf(b2) ? 0.5f : 1.0f;
    return a2 / (a2 + b2);
}

/* ---- one camera path ------------------------------------------------------------------------ */

static vec3 offset(const Job *j, const Hit *h, vec3 dir) {
    float e = j->s->eps + 2e-6f * fmaxf(fabsf(h->p.x), fmaxf(fabsf(h->p.y), fabsf(h->p.z)));
    return vadd(h->p, vscale(h->ng, vdot(dir, h->ng) > 0 ? e : -e));
}

/* `qmc`: the path's stratified uniforms (three pairs per bounce); `rng`: the library calls' seeds
 * and the roulette. */
static vec3 trace(Job *j, LayeredBsdf *lb, vec3 org, vec3 dir, Rng *rng, Qmc *qmc) {
    const Scene *s = j->s;
    vec3 L = v3(0, 0, 0), beta = v3(1, 1, 1);
    float prev_pdf = 0.0f;
    vec3 prev_n = v3(0, 0, 1);
    for (int depth = 0;; depth++) {
        float t, bu, bv;
        uint32_t prim;
        if (!intersect(j, org, dir, &t, &prim, &bu, &bv)) {
            if (s->has_env) {
                float w = 1.0f;
                if (depth > 0) {
                    float pl = s->p_env * fmaxf(0.0f, vdot(prev_n, dir)) / PI_F;
                    w = power_heuristic(prev_pdf, pl);
                }
                L = vadd(L, vscale(vmul(beta, s->env), w));
            }
            break;
        }
        Hit h;
        shade_hit(s, prim, bu, bv, dir, &h);
        if (h.m->emissive) {
            float w = 1.0f;
            if (depth > 0) {
                float cosl = fabsf(vdot(h.ng, dir));
                float pl = cosl > 0 ? (1.0f - s->p_env) * s->tri_light_pdf[prim] * t * t / cosl
                                    : 0.0f;
                w = power_heuristic(prev_pdf, pl);
            }
            L = vadd(L, vscale(vmul(beta, h.m->ke), w));
        }
        if (depth >= j->o->max_depth) break;

        LayeredShadingPoint sp = shading_point(&h);
        if (!j->o->lambert) {
            LayeredStatus st = layered_bsdf_resolve(lb, &h.m->layered, &sp);
            if (st != LAYERED_STATUS_OK) {
                /* shaded black: no light reflected, the path ends */
                lib_error(j, st, "layered_bsdf_resolve");
                break;
            }
        }
        vec3 wo_w = vscale(dir, -1.0f);
        vec3 wo = to_local(&h, wo_w);

        /* This bounce's stratified uniforms: the light sample's point, the light and BSDF
         * lobe choices, the BSDF sampler's direction. */
        float u1, u2, ul, ub[3];
        qmc_2d(qmc, &u1, &u2);
        qmc_2d(qmc, &ul, &ub[2]);
        qmc_2d(qmc, &ub[0], &ub[1]);

        /* Next-event estimation. */
        if (s->nlights || s->has_env) {
            uint64_t seed_eval = rng_u64(rng), seed_pdf = rng_u64(rng);
            vec3 wl_w = v3(0, 0, 0), Le = v3(0, 0, 0);
            float pl = 0.0f, maxt = INFINITY;
            if (s->has_env && ul < s->p_env) {
                vec3 wl = cosine_sample(u1, u2);
                pl = s->p_env * wl.z / PI_F;
                wl_w = to_world(&h, wl);
                Le = s->env;
            } else if (s->nlights) {
                float uc = s->has_env ? (ul - s->p_env) / (1.0f - s->p_env) : ul;
                size_t lo = 0, hi = s->nlights - 1;
                while (lo < hi) {
                    size_t mid = (lo + hi) / 2;
                    if (s->light_cdf[mid] <= uc) lo = mid + 1;
                    else hi = mid;
                }
                uint32_t lt = s->light_tri[lo];
                const Tri *tr = &s->tris[lt];
                vec3 p0 = load3(&s->pos[3 * tr->v[0]]), p1 = load3(&s->pos[3 * tr->v[1]]),
                     p2 = load3(&s->pos[3 * tr->v[2]]);
                float su = sqrtf(u1), b0 = 1.0f - su, b1 = u2 * su;
                vec3 q = vadd(vadd(vscale(p0, b0), vscale(p1, b1)), vscale(p2, 1.0f - b0 - b1));
                vec3 d = vsub(q, offset(j, &h, vsub(q, h.p)));
                float dist2 = vdot(d, d), dist = sqrtf(dist2);
                if (dist > 0) {
                    wl_w = vscale(d, 1.0f / dist);
                    vec3 nl = vnorm(vcross(vsub(p1, p0), vsub(p2, p0)));
                    float cosl = fabsf(vdot(nl, wl_w));
                    if (cosl > 1e-6f) {
                        pl = (1.0f - s->p_env) * s->tri_light_pdf[lt] * dist2 / cosl;
                        Le = s->mats[tr->mat].ke;
                        maxt = dist * (1.0f - 1e-3f);
                    }
                }
            }
            vec3 wl = to_local(&h, wl_w);
            if (pl > 0.0f && wl.z > 0.0f && vdot(wl_w, h.ng) > 0.0f &&
                !occluded(j, offset(j, &h, wl_w), wl_w, maxt)) {
                vec3 f = bsdf_eval(j, &h, &sp, lb, wl, wo, seed_eval);
                if (f.x != 0.0f || f.y != 0.0f || f.z != 0.0f) {
                    /* density of the BSDF sampler for this direction, sampling from the view */
                    float pb = bsdf_pdf(j, lb, wo, wl, seed_pdf);
                    float w = power_heuristic(pl, pb);
                    L = vadd(L, vscale(vmul(vmul(beta, f), Le), wl.z / pl * w));
                }
            }
        }

        /* BSDF sampling: continue the path. */
        vec3 nwo, weight;
        float pdf;
        if (!bsdf_sample(j, &h, &sp, lb, wo, rng, ub, &nwo, &weight, &pdf)) break;
        vec3 nd = vnorm(to_world(&h, nwo));
        /* A direction on the other side of the geometry than the shading frame says: drop it. */
        if ((nwo.z > 0.0f) != (vdot(nd, h.ng) > 0.0f)) break;
        beta = vmul(beta, weight);
        if (!(vmax(beta) > 0.0f) || !vfinite(beta)) break;
        prev_pdf = pdf;
        prev_n = h.ns;
        org = offset(j, &h, nd);
        dir = nd;
        if (depth >= 3) {
            float q = fminf(0.95f, vmax(beta));
            if (rng_float(rng) >= q) break;
            beta = vscale(beta, 1.0f / q);
        }
    }
    return L;
}

/* ---- threads -------------------------------------------------------------------------------- */

static void *worker(void *arg) {
    Job *j = arg;
    const Options *o = j->o;
    float aspect = (float)o->width / (float)o->height;
    /* This thread's shading state, resolved at every hit. NULL (out of memory) fails every
     * resolve, which is counted and shaded black like any failed call. */
    LayeredBsdf *lb = o->lambert ? NULL : layered_bsdf_new();
    if (!o->lambert && !lb) lib_error(j, LAYERED_STATUS_INTERNAL, "layered_bsdf_new");
    for (;;) {
        int y = atomic_fetch_add(&j->next_row, 1);
        if (y >= o->height) break;
        for (int x = 0; x < o->width; x++) {
            uint64_t pixel = (uint64_t)y * (uint64_t)o->width + (uint64_t)x;
            double *acc = &j->accum[3 * pixel];
            for (int smp = j->s0; smp < j->s1; smp++) {
                Rng rng = rng_for(o->seed, pixel, (uint64_t)smp);
                Qmc q = qmc_for(o->seed, pixel, (uint32_t)smp);
                float jx, jy;
                qmc_2d(&q, &jx, &jy);
                float px = (2.0f * ((float)x + jx) / (float)o->width - 1.0f) * j->tan_half * aspect;
                float py = (1.0f - 2.0f * ((float)y + jy) / (float)o->height) * j->tan_half;
                vec3 dir = vnorm(vadd(j->cam_fwd, vadd(vscale(j->cam_right, px), vscale(j->cam_up, py))));
                vec3 L = trace(j, lb, o->cam_pos, dir, &rng, &q);
                if (!vfinite(L)) {
                    atomic_fetch_add(&j->nonfinite, 1);
                    continue;
                }
                acc[0] += L.x;
                acc[1] += L.y;
                acc[2] += L.z;
            }
        }
        atomic_fetch_add(&j->paths, (uint64_t)o->width * (uint64_t)(j->s1 - j->s0));
        if (atomic_fetch_add(&j->rows_done, 1) + 1 == o->height) {
            pthread_mutex_lock(&j->mu);
            pthread_cond_broadcast(&j->done);
            pthread_mutex_unlock(&j->mu);
        }
    }
    layered_bsdf_free(lb);
    return NULL;
}

static void progress(const Options *o, double frac, double elapsed, double samples, int final) {
    static int last_decile = -1;
    if (o->quiet) return;
    double rate = elapsed > 0 ? samples / elapsed : 0;
    double eta = frac > 0 ? elapsed * (1.0 - frac) / frac : 0;
    int tty = isatty(2);
    if (!tty) {
        int dec = (int)(frac * 10.0);
        if (dec == last_decile) return; /* not a terminal: one line per 10% */
        last_decile = dec;
    }
    char bar[31];
    int fill = (int)(frac * 30.0 + 0.5);
    for (int i = 0; i < 30; i++) bar[i] = i < fill ? '#' : '-';
    bar[30] = '\0';
    fprintf(stderr, "%s[%s] %5.1f%%  %7.3f Msamples/s  ETA %4.0fs%s", tty ? "\r" : "", bar,
            100.0 * frac, rate * 1e-6, eta, tty && !final ? "  " : "\n");
    fflush(stderr);
}

static void embree_error(void *user, enum RTCError code, const char *str) {
    (void)user;
    fprintf(stderr, "pathtracer: embree error %d: %s\n", (int)code, str ? str : "");
}

int render(const Scene *s, const Options *o, RenderResult *r, char *err, size_t errlen) {
    RTCDevice dev = rtcNewDevice(NULL);
    if (!dev) {
        snprintf(err, errlen, "cannot create the Embree device (error %d)", (int)rtcGetDeviceError(NULL));
        return -1;
    }
    rtcSetDeviceErrorFunction(dev, embree_error, NULL);
    RTCScene rs = rtcNewScene(dev);
    RTCGeometry g = rtcNewGeometry(dev, RTC_GEOMETRY_TYPE_TRIANGLE);
    float *vb = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                        3 * sizeof(float), s->npos);
    unsigned *ib = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                           3 * sizeof(unsigned), s->ntris);
    if (!vb || !ib) {
        snprintf(err, errlen, "Embree could not allocate the geometry buffers");
        rtcReleaseGeometry(g);
        rtcReleaseScene(rs);
        rtcReleaseDevice(dev);
        return -1;
    }
    memcpy(vb, s->pos, s->npos * 3 * sizeof(float));
    for (size_t i = 0; i < s->ntris; i++)
        for (int k = 0; k < 3; k++) ib[3 * i + k] = (unsigned)s->tris[i].v[k];
    rtcCommitGeometry(g);
    rtcAttachGeometry(rs, g);
    rtcReleaseGeometry(g);
    rtcCommitScene(rs);

    size_t npix = (size_t)o->width * (size_t)o->height;
    Job *j = calloc(1, sizeof *j);
    double *accum = calloc(npix * 3, sizeof(double));
    pthread_t *th = calloc((size_t)o->threads, sizeof(pthread_t));
    if (!j || !accum || !th) {
        free(j);
        free(accum);
        free(th);
        rtcReleaseScene(rs);
        rtcReleaseDevice(dev);
        snprintf(err, errlen, "out of memory for a %dx%d image", o->width, o->height);
        return -1;
    }
    j->s = s;
    j->o = o;
    j->rtc = rs;
    j->accum = accum;
    vec3 fwd = vnorm(vsub(o->cam_target, o->cam_pos));
    vec3 up = fabsf(fwd.y) > 0.999f ? v3(0, 0, -1) : v3(0, 1, 0);
    j->cam_fwd = fwd;
    j->cam_right = vnorm(vcross(fwd, up));
    j->cam_up = vcross(j->cam_right, fwd);
    j->tan_half = tanf(0.5f * o->fov_deg * PI_F / 180.0f);
    pthread_condattr_t ca;
    pthread_condattr_init(&ca);
    pthread_condattr_setclock(&ca, CLOCK_MONOTONIC);
    pthread_mutex_init(&j->mu, NULL);
    pthread_cond_init(&j->done, &ca);
    pthread_condattr_destroy(&ca);

    double t0 = now_s();
    int done = 0, pass_spp = o->time_budget > 0 ? 1 : o->spp;
    int rc = 0;
    for (;;) {
        j->s0 = done;
        j->s1 = done + pass_spp;
        atomic_store(&j->next_row, 0);
        atomic_store(&j->rows_done, 0);
        int started = 0;
        for (int i = 0; i < o->threads; i++) {
            if (pthread_create(&th[i], NULL, worker, j) != 0) break;
            started++;
        }
        if (started == 0) {
            snprintf(err, errlen, "cannot start threads");
            rc = -1;
            break;
        }
        pthread_mutex_lock(&j->mu);
        while (atomic_load(&j->rows_done) < o->height) {
            struct timespec until;
            clock_gettime(CLOCK_MONOTONIC, &until);
            until.tv_nsec += 100 * 1000 * 1000;
            if (until.tv_nsec >= 1000000000L) {
                until.tv_sec++;
                until.tv_nsec -= 1000000000L;
            }
            pthread_cond_timedwait(&j->done, &j->mu, &until);
            if (atomic_load(&j->rows_done) >= o->height) break;
            double el = now_s() - t0;
            double frac = o->time_budget > 0
                              ? fmin(1.0, el / o->time_budget)
                              : (double)atomic_load(&j->rows_done) / o->height;
            progress(o, frac, el, (double)atomic_load(&j->paths), 0);
        }
        pthread_mutex_unlock(&j->mu);
        for (int i = 0; i < started; i++) pthread_join(th[i], NULL);
        done = j->s1;
        if (o->time_budget <= 0) break;
        /* Equal time: as many samples as fit in what is left, at most --spp in all (or 2^24),
         * in passes at most twice as long as what is done (for the ETA). In double: a fast
         * render with a long budget fits more than INT_MAX samples. */
        double el = now_s() - t0, per_spp = fmax(el / done, 1e-12), left = o->time_budget - el;
        double next = floor(left / per_spp);
        next = fmin(next, (double)((o->spp > 0 ? o->spp : 1 << 24) - done));
        next = fmin(next, 2.0 * done);
        if (!(next >= 1)) break;
        pass_spp = (int)next;
    }
    r->seconds = now_s() - t0;
    progress(o, 1.0, r->seconds, (double)atomic_load(&j->paths), 1);

    r->rgb = malloc(npix * 3 * sizeof(float));
    if (rc == 0 && !r->rgb) {
        snprintf(err, errlen, "out of memory");
        rc = -1;
    }
    if (rc == 0)
        for (size_t i = 0; i < npix * 3; i++) r->rgb[i] = (float)(accum[i] / done);
    r->spp = done;
    r->lib_errors = atomic_load(&j->lib_errors);
    r->first_status = j->first_status;
    r->first_call = j->first_call;
    r->nonfinite = atomic_load(&j->nonfinite);
    r->paths = atomic_load(&j->paths);
    pthread_cond_destroy(&j->done);
    pthread_mutex_destroy(&j->mu);
    free(th);
    free(accum);
    free(j);
    rtcReleaseScene(rs);
    rtcReleaseDevice(dev);
    return rc;
}
