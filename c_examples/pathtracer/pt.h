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
