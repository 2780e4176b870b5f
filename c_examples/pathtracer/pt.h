/* pathtracer: a small Embree 3 path tracer that shades every surface through liblayered.
 *
 * Shared declarations: vector helpers, the random-number hash, the scene (OBJ geometry, MTL and
 * layered materials, textures, emitters) and the entry points of each file. */
#ifndef PT_H
#define PT_H

#include <math.h>
#include <stddef.h>
#include <stdint.h>

#include "layered.h"

/* ---- small vector type -------------------------------------------------------------------- */

typedef struct {
    float x, y, z;
} vec3;

static inline vec3 v3(float x, float y, float z) {
    vec3 r = {x, y, z};
    return r;
}
static inline vec3 vadd(vec3 a, vec3 b) { return v3(a.x + b.x, a.y + b.y, a.z + b.z); }
static inline vec3 vsub(vec3 a, vec3 b) { return v3(a.x - b.x, a.y - b.y, a.z - b.z); }
static inline vec3 vmul(vec3 a, vec3 b) { return v3(a.x * b.x, a.y * b.y, a.z * b.z); }
static inline vec3 vscale(vec3 a, float s) { return v3(a.x * s, a.y * s, a.z * s); }
static inline float vdot(vec3 a, vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
static inline vec3 vcross(vec3 a, vec3 b) {
    return v3(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}
static inline float vlen(vec3 a) { return sqrtf(vdot(a, a)); }
static inline vec3 vnorm(vec3 a) {
    float l = vlen(a);
    return l > 0.0f ? vscale(a, 1.0f / l) : a;
}
static inline float vmax(vec3 a) { return fmaxf(a.x, fmaxf(a.y, a.z)); }
static inline int vfinite(vec3 a) { return isfinite(a.x) && isfinite(a.y) && isfinite(a.z); }
static inline vec3 load3(const float *p) { return v3(p[0], p[1], p[2]); }
static inline float luminance(vec3 c) { return 0.2126f * c.x + 0.7152f * c.y + 0.0722f * c.z; }

/* ---- deterministic random numbers: a counter-based hash (SplitMix64) ----------------------- */

static inline uint64_t mix64(uint64_t z) {
    z += 0x9e3779b97f4a7c15ULL;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

typedef struct {
    uint64_t state;
} Rng;

/* One independent stream per (image seed, pixel, sample): the image does not depend on which
 * thread renders which pixel, nor on the order. */
static inline Rng rng_for(uint64_t seed, uint64_t pixel, uint64_t sample) {
    Rng r;
    r.state = mix64(seed ^ mix64(pixel ^ mix64(sample + 0x5851f42d4c957f2dULL)));
    return r;
}
static inline uint64_t rng_u64(Rng *r) {
    r->state += 0x9e3779b97f4a7c15ULL;
    return mix64(r->state);
}
static inline float rng_float(Rng *r) { return (float)(rng_u64(r) >> 40) * (1.0f / 16777216.0f); }

/* ---- stratified samples --------------------------------------------------------------------
 * A camera path's 2D decisions (the pixel position, then at every bounce the light sample's
 * point, the light and BSDF lobe choices, the BSDF sampler's direction) each take the next
 * pair of a shuffled, scrambled Sobol sequence (after Burley 2020): pair k of sample i is
 * point s_k(i) of the first two Sobol dimensions, a (0,2)-sequence (the first 2^m points put
 * one point in each of the 2^m elementary boxes, for every m), with s_k a nested permutation of
 * the sample indices that maps the first 2^m indices onto an aligned block of 2^m points (the
 * same stratification) in an order independent of the other pairs', and each coordinate
 * randomised by nested uniform (Owen) scrambling. Both use a hash whose steps only let a bit
 * change the bits above it, on the bit-reversed value (Laine and Karras 2011). Keyed by (image
 * seed, pixel), so any number of samples, added in passes, stays stratified and unbiased: a
 * pixel crossed by an edge converges at about n^-1.5 instead of n^-1, and so do smooth soft
 * shadows and glossy reflections. */

static inline uint32_t reverse32(uint32_t x) {
    x = ((x >> 1) & 0x55555555u) | ((x & 0x55555555u) << 1);
    x = ((x >> 2) & 0x33333333u) | ((x & 0x33333333u) << 2);
    x = ((x >> 4) & 0x0f0f0f0fu) | ((x & 0x0f0f0f0fu) << 4);
    x = ((x >> 8) & 0x00ff00ffu) | ((x & 0x00ff00ffu) << 8);
    return (x >> 16) | (x << 16);
}

/* Sobol point i in its first two dimensions, as 32-bit fractions: the van der Corput sequence,
 * and the dimension of the polynomial x + 1 (direction numbers v_k = v_(k-1) ^ (v_(k-1) >> 1)). */
static inline void sobol2(uint32_t i, uint32_t *x, uint32_t *y) {
    *x = reverse32(i);
    uint32_t s = 0, v = 1u << 31;
    for (; i; i >>= 1, v ^= v >> 1)
        if (i & 1u) s ^= v;
    *y = s;
}

/* Nested uniform scrambling of a 32-bit fraction. Adding, multiplying by an odd number and
 * xor-ing with a multiple by an even number are bijections in which bit k depends only on bits
 * 0..k; applied to the reversed fraction, each digit's permutation depends only on the digits
 * above it, as Owen's scrambling requires. On a sample index (not a fraction) the same map
 * keeps every aligned block of 2^m indices together. */
static inline uint32_t owen_scramble(uint32_t x, uint32_t seed) {
    x = reverse32(x);
    x += seed;
    x ^= x * 0x3c6ef372u;
    x *= (seed >> 15) | 1u;
    x ^= x * 0x7f4a7c16u;
    x += seed >> 9;
    x ^= x * 0xa54ff53au;
    return reverse32(x);
}

typedef struct {
    uint64_t key;   /* (image seed, pixel) */
    uint32_t index; /* the pixel's sample index */
    uint32_t pair;  /* pairs drawn so far */
} Qmc;

static inline Qmc qmc_for(uint64_t seed, uint64_t pixel, uint32_t index) {
    Qmc q = {mix64(seed ^ mix64(pixel + 0x2545f4914f6cdd1dULL)), index, 0};
    return q;
}

/* The path's next pair of stratified uniforms, in [0, 1). */
static inline void qmc_2d(Qmc *q, float *u, float *v) {
    uint64_t h1 = mix64(q->key + 2u * q->pair), h2 = mix64(q->key + 2u * q->pair + 1u);
    q->pair++;
    uint32_t x, y;
    sobol2(owen_scramble(q->index, (uint32_t)h1), &x, &y);
    *u = (float)(owen_scramble(x, (uint32_t)(h1 >> 32)) >> 8) * (1.0f / 16777216.0f);
    *v = (float)(owen_scramble(y, (uint32_t)h2) >> 8) * (1.0f / 16777216.0f);
}

/* ---- scene ---------------------------------------------------------------------------------- */

enum { TEX_UNUSED = 0, TEX_COLOR, TEX_LINEAR, TEX_NORMAL };

typedef struct {
    char *path;        /* as resolved on disk */
    char *origin;      /* where it was referenced, for messages ("demo.mtl:4", "textures[2]") */
    int kind;          /* TEX_* from how materials use it */
    int w, h;
    float *texels;     /* w*h*3 floats: linear RGB, or the decoded normal for TEX_NORMAL */
} Texture;

typedef struct {
    char *name;
    vec3 kd, ke;
    int map_kd;        /* texture index or -1 */
    int map_norm;      /* texture index or -1 */
    int defined;       /* seen in an MTL file */
    int used_line;     /* first usemtl line, for messages */
    int from_json;     /* layered stack from the JSON file (else the Kd fallback) */
    int emissive;
    LayeredMaterial layered;
} Material;

typedef struct {
    int32_t v[3], t[3], n[3]; /* 0-based; -1 when absent */
    int32_t mat;
} Tri;

typedef struct {
    float *pos;  size_t npos, cap_pos;   /* 3 floats each */
    float *uv;   size_t nuv, cap_uv;     /* 2 floats each */
    float *nrm;  size_t nnrm, cap_nrm;   /* 3 floats each */
    Tri *tris;   size_t ntris, cap_tris;
    Material *mats; size_t nmats, cap_mats;
    Texture *tex; size_t ntex, cap_tex;

    /* emitters: triangles whose material has Ke > 0, chosen by area x luminance(Ke) */
    uint32_t *light_tri; float *light_cdf; size_t nlights;
    float *tri_light_pdf; /* per triangle: P(choose it) / area, 0 for non-emitters */
    double light_power;
    vec3 env;             /* constant environment radiance */
    int has_env;
    float p_env;          /* probability that next-event estimation picks the environment */

    vec3 bmin, bmax;
    float eps;            /* ray offset, relative to the scene size */
} Scene;

/* obj.c: parses an OBJ and the MTL files it names. 0 on success; otherwise writes `err`. */
int scene_load_obj(Scene *s, const char *path, char *err, size_t errlen);
void scene_free(Scene *s);
/* The index of texture `dir` + `file` (an existing one if that path is already listed), or -1
 * with `err`. */
int scene_add_texture(Scene *s, const char *dir, const char *file, const char *origin, char *err,
                      size_t errlen);

/* obj.c, file and path helpers the other files share. */
char *pt_strdup(const char *s);
char *read_file(const char *path, size_t *len, char *err, size_t errlen);
char *dir_of(const char *path); /* "a/b/c.obj" -> "a/b/" ; "c.obj" -> "" */
char *join_path(const char *dir, const char *file);

/* materials.c: JSON stacks through liblayered, Kd fallbacks, texture loading, emitters. */
int scene_load_materials(Scene *s, const char *json_path, int lambert_only, char *err,
                         size_t errlen);
int scene_load_textures(Scene *s, char *err, size_t errlen);
int scene_build_lights(Scene *s, char *err, size_t errlen);
void texture_callback(void *user, const LayeredTextureQuery *q, float *out);

/* image.c */
int write_pfm(const char *path, int w, int h, const float *rgb, char *err, size_t errlen);
int read_pfm(const char *path, int *w, int *h, float **rgb, char *err, size_t errlen);
int write_png(const char *path, int w, int h, const float *rgb, float exposure, char *err,
              size_t errlen);

/* render.c */
typedef struct {
    int width, height;
    int spp;              /* samples per pixel (with --time: the maximum, 0 = unlimited) */
    double time_budget;   /* seconds; 0 = render exactly spp */
    int threads;
    uint64_t seed;
    int lambert;          /* shade with a host-side Lambertian (no library calls): a preview */
    int quiet;
    int max_depth;        /* safety net only: Russian roulette ends paths long before */
    vec3 cam_pos, cam_target;
    float fov_deg;
} Options;

typedef struct {
    float *rgb;              /* width*height*3, top row first */
    int spp;                 /* samples per pixel rendered */
    double seconds;
    uint64_t lib_errors;     /* library calls that returned a non-OK status */
    uint32_t first_status;
    const char *first_call;
    uint64_t nonfinite;      /* path samples dropped because they were NaN/Inf */
    uint64_t paths;
} RenderResult;

int render(const Scene *s, const Options *o, RenderResult *r, char *err, size_t errlen);

#endif
