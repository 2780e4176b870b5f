/* Materials and textures.
 *
 * - The JSON material file maps MTL material names to layered stacks. liblayered reads all of
 *   it: the names (`layered_json_material_names`), the stacks (`layered_material_from_json`) and
 *   the top-level "textures" array (`layered_json_textures`: image paths relative to the JSON
 *   file; `{"texture": N}` in a stack names entry N counting from 1, as library texture ids
 *   start at 1). The images themselves are the host's: scene texture i (0-based) is library
 *   texture id i + 1 everywhere.
 * - Materials the JSON does not list fall back to their MTL `Kd` (or `map_Kd`) as a one-layer
 *   diffuse stack, with `norm`/`map_Bump` as its normal map. Names in the JSON that the MTL does
 *   not define are an error.
 * - Textures are decoded once with stb_image and served to the library by `texture_callback`:
 *   colour maps as linear RGB (sRGB-decoded when used as an albedo), normal maps as unit
 *   tangent-space normals. */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <stb/stb_image.h>

#include "pt.h"

/* A library error as `file:line:column: [material 'name': ]message (status)`. The library's
 * message is self-contained (it starts with "line L, column C: " and names the layer and field),
 * so its location prefix is dropped here rather than printed twice. */
static void json_error(char *err, size_t errlen, const char *json_path, const char *material,
                       LayeredStatus st, const LayeredError *e) {
    char where[160] = "", prefix[64];
    if (material) snprintf(where, sizeof where, "material '%s': ", material);
    const char *msg = e->message[0] ? e->message : layered_status_str(st);
    snprintf(prefix, sizeof prefix, "line %u, column %u: ", e->line, e->column);
    if (strncmp(msg, prefix, strlen(prefix)) == 0) msg += strlen(prefix);
    if (e->line > 0)
        snprintf(err, errlen, "%s:%u:%u: %s%s (%s)", json_path, e->line, e->column, where, msg,
                 layered_status_str(st));
    else
        snprintf(err, errlen, "%s: %s%s (%s)", json_path, where, msg, layered_status_str(st));
}

/* One of the library's JSON list calls (material names, texture paths): `*count` NUL-terminated
 * strings one after another in a malloc'd buffer, or NULL with `err`. A decoded JSON string is
 * shorter than its quoted text, so `len + 1` bytes always hold the list. */
typedef LayeredStatus (*JsonListFn)(const char *json, size_t len, char *buf, size_t cap,
                                    uint32_t *count, LayeredError *error);

static char *json_list(JsonListFn list, const char *text, size_t len, const char *json_path,
                       uint32_t *count, char *err, size_t errlen) {
    char *buf = malloc(len + 1);
    if (!buf) {
        snprintf(err, errlen, "out of memory");
        return NULL;
    }
    LayeredError e;
    memset(&e, 0, sizeof e);
    LayeredStatus st = list(text, len, buf, len + 1, count, &e);
    if (st != LAYERED_STATUS_OK) {
        json_error(err, errlen, json_path, NULL, st, &e);
        free(buf);
        return NULL;
    }
    return buf;
}

/* Appends the entries of the file's "textures" array to the scene's textures (so JSON texture
 * N is scene texture N - 1). Two entries naming one image would shift every later id, so they
 * are refused. Returns the count, or -1 with `err`. */
static int json_textures(Scene *s, const char *text, size_t len, const char *json_path,
                         char *err, size_t errlen) {
    uint32_t count = 0;
    char *paths = json_list(layered_json_textures, text, len, json_path, &count, err, errlen);
    char *dir = paths ? dir_of(json_path) : NULL;
    int rc = paths ? (int)count : -1;
    if (paths && !dir) {
        snprintf(err, errlen, "out of memory");
        rc = -1;
    }
    const char *file = paths;
    for (uint32_t i = 0; rc >= 0 && i < count; i++, file += strlen(file) + 1) {
        char origin[1200];
        snprintf(origin, sizeof origin, "%s: textures[%u]", json_path, (unsigned)i);
        int id = scene_add_texture(s, dir, file, origin, err, errlen);
        if (id >= 0 && id != (int)i)
            snprintf(err, errlen, "%s: textures[%u] ('%s') is listed twice", json_path,
                     (unsigned)i, file);
        if (id != (int)i) rc = -1;
    }
    free(dir);
    free(paths);
    return rc;
}

/* ---- materials ------------------------------------------------------------------------------ */

static void set_const(LayeredParam *p, float r, float g, float b) {
    p->value[0] = r;
    p->value[1] = g;
    p->value[2] = b;
    p->texture = LAYERED_NO_TEXTURE;
}

static void fallback_material(Material *m) {
    layered_material_init(&m->layered);
    m->layered.num_layers = 1;
    LayeredLayer *l = &m->layered.layers[0];
    l->kind = LAYERED_LAYER_KIND_DIFFUSE;
    set_const(&l->albedo, m->kd.x, m->kd.y, m->kd.z);
    if (m->map_kd >= 0) l->albedo.texture = m->map_kd + 1;
    l->normal_map = m->map_norm >= 0 ? m->map_norm + 1 : LAYERED_NO_TEXTURE;
}

/* Records how a texture is used; a texture used both as a normal map and as a colour is an
 * error (it cannot be decoded both ways). */
static int use_texture(Scene *s, int id, int kind, const char *mat, int layer, const char *field,
                       char *err, size_t errlen) {
    if (id == LAYERED_NO_TEXTURE) return 0;
    if (id < 1 || (size_t)id > s->ntex) {
        snprintf(err, errlen,
                 "material '%s' layer %d %s names texture %d, but there are %zu textures "
                 "(ids start at 1)",
                 mat, layer, field, id, s->ntex);
        return -1;
    }
    Texture *t = &s->tex[id - 1];
    if (t->kind != TEX_UNUSED && t->kind != kind &&
        (t->kind == TEX_NORMAL || kind == TEX_NORMAL)) {
        snprintf(err, errlen, "texture %d (%s) is used both as a normal map and as a colour", id,
                 t->path);
        return -1;
    }
    if (t->kind == TEX_UNUSED || t->kind == TEX_LINEAR) t->kind = kind;
    return 0;
}

static int check_textures(Scene *s, Material *m, char *err, size_t errlen) {
    for (uint32_t i = 0; i < m->layered.num_layers && i < LAYERED_MAX_LAYERS; i++) {
        LayeredLayer *l = &m->layered.layers[i];
        struct {
            LayeredParam *p;
            const char *name;
            int kind;
        } params[] = {
            {&l->ior, "ior", TEX_LINEAR},         {&l->eta, "eta", TEX_LINEAR},
            {&l->k, "k", TEX_LINEAR},             {&l->alpha_u, "alpha_u", TEX_LINEAR},
            {&l->alpha_v, "alpha_v", TEX_LINEAR}, {&l->albedo, "albedo", TEX_COLOR},
            {&l->thickness, "thickness", TEX_LINEAR}, {&l->sigma_t, "sigma_t", TEX_LINEAR},
            {&l->g, "g", TEX_LINEAR},             {&l->sggx_diag, "sggx_diag", TEX_LINEAR},
            {&l->sggx_offdiag, "sggx_offdiag", TEX_LINEAR},
        };
        for (size_t k = 0; k < sizeof params / sizeof params[0]; k++)
            if (use_texture(s, params[k].p->texture, params[k].kind, m->name, (int)i,
                            params[k].name, err, errlen))
                return -1;
        if (use_texture(s, l->normal_map, TEX_NORMAL, m->name, (int)i, "normal_map", err, errlen))
            return -1;
    }
    return 0;
}

int scene_load_materials(Scene *s, const char *json_path, int lambert_only, char *err,
                         size_t errlen) {
    /* MTL-defined textures were appended while parsing the OBJ; JSON texture ids must come
     * first, so move the MTL ones behind the JSON ones by loading JSON into a fresh table. */
    size_t nmtl_tex = s->ntex;
    Texture *mtl_tex = s->tex;
    s->tex = NULL;
    s->ntex = s->cap_tex = 0;
    int rc = 0;
    char *text = NULL;
    size_t len = 0;
    if (json_path && !lambert_only) {
        text = read_file(json_path, &len, err, errlen);
        if (!text) rc = -1;
        /* Names, checked against the MTL. */
        char *names = NULL;
        uint32_t count = 0;
        if (rc == 0) {
            names = json_list(layered_json_material_names, text, len, json_path, &count, err,
                              errlen);
            if (!names) rc = -1;
        }
        if (rc == 0) {
            char unknown[512] = "";
            size_t nunknown = 0;
            const char *p = names;
            for (uint32_t i = 0; i < count; i++, p += strlen(p) + 1) {
                int mi = -1;
                for (size_t k = 0; k < s->nmats; k++)
                    if (strcmp(s->mats[k].name, p) == 0) mi = (int)k;
                if (mi < 0) {
                    size_t used = strlen(unknown);
                    snprintf(unknown + used, sizeof unknown - used, "%s'%s'", nunknown ? ", " : "", p);
                    nunknown++;
                } else {
                    s->mats[mi].from_json = 1;
                }
            }
            if (nunknown) {
                snprintf(err, errlen,
                         "%s: unknown material name%s %s: not defined by the OBJ's MTL files",
                         json_path, nunknown > 1 ? "s" : "", unknown);
                rc = -1;
            }
        }
        free(names);
        if (rc == 0 && json_textures(s, text, len, json_path, err, errlen) < 0) rc = -1;
    }
    /* Append the MTL textures behind the JSON ones and remap the MTL references. */
    int *remap = malloc((nmtl_tex + 1) * sizeof(int));
    for (size_t i = 0; i < nmtl_tex; i++) {
        if (rc == 0 && remap) {
            remap[i] = scene_add_texture(s, "", mtl_tex[i].path, mtl_tex[i].origin, err, errlen);
            if (remap[i] < 0) rc = -1;
        }
        free(mtl_tex[i].path);
        free(mtl_tex[i].origin);
    }
    free(mtl_tex);
    if (!remap && rc == 0) {
        snprintf(err, errlen, "out of memory");
        rc = -1;
    }
    for (size_t i = 0; rc == 0 && i < s->nmats; i++) {
        Material *m = &s->mats[i];
        if (m->map_kd >= 0) m->map_kd = remap[m->map_kd];
        if (m->map_norm >= 0) m->map_norm = remap[m->map_norm];
        m->emissive = m->ke.x > 0 || m->ke.y > 0 || m->ke.z > 0;
        if (m->from_json) {
            LayeredError e;
            memset(&e, 0, sizeof e);
            LayeredStatus st = layered_material_from_json(text, len, m->name, &m->layered, &e);
            if (st != LAYERED_STATUS_OK) {
                json_error(err, errlen, json_path, m->name, st, &e);
                rc = -1;
                break;
            }
        } else {
            fallback_material(m);
        }
        m->layered.texture_fn = texture_callback;
        m->layered.texture_user = s;
        if (check_textures(s, m, err, errlen)) {
            rc = -1;
            break;
        }
    }
    free(remap);
    free(text);
    return rc;
}

/* ---- textures ------------------------------------------------------------------------------- */

static float srgb_to_linear(float c) {
    return c <= 0.04045f ? c / 12.92f : powf((c + 0.055f) / 1.055f, 2.4f);
}

int scene_load_textures(Scene *s, char *err, size_t errlen) {
    for (size_t i = 0; i < s->ntex; i++) {
        Texture *t = &s->tex[i];
        if (t->kind == TEX_UNUSED) continue;
        int w, h, comp;
        int hdr = stbi_is_hdr(t->path);
        float *px = NULL;
        unsigned char *px8 = NULL;
        if (hdr) px = stbi_loadf(t->path, &w, &h, &comp, 3);
        else px8 = stbi_load(t->path, &w, &h, &comp, 3);
        if (!px && !px8) {
            snprintf(err, errlen, "texture '%s' (%s): cannot load: %s", t->path, t->origin,
                     stbi_failure_reason());
            return -1;
        }
        if (w <= 0 || h <= 0 || (size_t)w * (size_t)h > ((size_t)1 << 28)) {
            stbi_image_free(px ? (void *)px : (void *)px8);
            snprintf(err, errlen, "texture '%s': unsupported size %dx%d", t->path, w, h);
            return -1;
        }
        size_t n = (size_t)w * (size_t)h;
        t->texels = malloc(n * 3 * sizeof(float));
        if (!t->texels) {
            stbi_image_free(px ? (void *)px : (void *)px8);
            snprintf(err, errlen, "texture '%s': out of memory", t->path);
            return -1;
        }
        for (size_t k = 0; k < n * 3; k++) {
            float c = px ? px[k] : px8[k] / 255.0f;
            if (!isfinite(c)) c = 0.0f;
            if (t->kind == TEX_COLOR && !px) c = srgb_to_linear(c);
            if (t->kind == TEX_NORMAL) c = px ? c : 2.0f * c - 1.0f;
            t->texels[k] = c;
        }
        stbi_image_free(px ? (void *)px : (void *)px8);
        t->w = w;
        t->h = h;
    }
    return 0;
}

/* The library's texture callback: bilinear lookup with wrapping, v = 0 at the image bottom. */
void texture_callback(void *user, const LayeredTextureQuery *q, float *out) {
    const Scene *s = user;
    out[0] = out[1] = out[2] = 0.0f;
    out[3] = 1.0f;
    if (q->texture < 1 || (size_t)q->texture > s->ntex || !s->tex[q->texture - 1].texels) {
        out[2] = 1.0f; /* cannot happen: ids are checked at load time */
        return;
    }
    const Texture *t = &s->tex[q->texture - 1];
    float u = q->uv[0], v = q->uv[1];
    if (!isfinite(u)) u = 0.0f;
    if (!isfinite(v)) v = 0.0f;
    u -= floorf(u);
    v -= floorf(v);
    float x = u * (float)t->w - 0.5f, y = (1.0f - v) * (float)t->h - 0.5f;
    float fx = floorf(x), fy = floorf(y);
    float ax = x - fx, ay = y - fy;
    int x0 = ((int)fx % t->w + t->w) % t->w, y0 = ((int)fy % t->h + t->h) % t->h;
    int x1 = (x0 + 1) % t->w, y1 = (y0 + 1) % t->h;
    const float *p00 = &t->texels[3 * ((size_t)y0 * t->w + x0)];
    const float *p10 = &t->texels[3 * ((size_t)y0 * t->w + x1)];
    const float *p01 = &t->texels[3 * ((size_t)y1 * t->w + x0)];
    const float *p11 = &t->texels[3 * ((size_t)y1 * t->w + x1)];
    for (int c = 0; c < 3; c++)
        out[c] = (1 - ay) * ((1 - ax) * p00[c] + ax * p10[c]) + ay * ((1 - ax) * p01[c] + ax * p11[c]);
    if (t->kind == TEX_NORMAL) {
        vec3 n = v3(out[0], out[1], fmaxf(out[2], 1e-3f));
        float l = vlen(n);
        n = l > 0 ? vscale(n, 1.0f / l) : v3(0, 0, 1);
        out[0] = n.x;
        out[1] = n.y;
        out[2] = n.z;
    }
}

/* ---- emitters ------------------------------------------------------------------------------- */

int scene_build_lights(Scene *s, char *err, size_t errlen) {
    s->tri_light_pdf = calloc(s->ntris ? s->ntris : 1, sizeof(float));
    s->light_tri = malloc((s->ntris ? s->ntris : 1) * sizeof(uint32_t));
    s->light_cdf = malloc((s->ntris ? s->ntris : 1) * sizeof(float));
    if (!s->tri_light_pdf || !s->light_tri || !s->light_cdf) {
        snprintf(err, errlen, "out of memory");
        return -1;
    }
    double total = 0.0;
    double *acc = malloc((s->ntris ? s->ntris : 1) * sizeof(double));
    if (!acc) {
        snprintf(err, errlen, "out of memory");
        return -1;
    }
    for (size_t i = 0; i < s->ntris; i++) {
        const Tri *t = &s->tris[i];
        const Material *m = &s->mats[t->mat];
        if (!m->emissive) continue;
        vec3 p0 = load3(&s->pos[3 * t->v[0]]);
        vec3 p1 = load3(&s->pos[3 * t->v[1]]);
        vec3 p2 = load3(&s->pos[3 * t->v[2]]);
        double area = 0.5 * vlen(vcross(vsub(p1, p0), vsub(p2, p0)));
        double power = area * luminance(m->ke);
        if (!(area > 0.0) || !(power > 0.0)) continue;
        total += power;
        acc[s->nlights] = total;
        s->light_tri[s->nlights++] = (uint32_t)i;
    }
    for (size_t k = 0; k < s->nlights; k++) {
        s->light_cdf[k] = (float)(acc[k] / total);
        const Tri *t = &s->tris[s->light_tri[k]];
        const Material *m = &s->mats[t->mat];
        vec3 p0 = load3(&s->pos[3 * t->v[0]]);
        vec3 p1 = load3(&s->pos[3 * t->v[1]]);
        vec3 p2 = load3(&s->pos[3 * t->v[2]]);
        double area = 0.5 * vlen(vcross(vsub(p1, p0), vsub(p2, p0)));
        /* P(pick) / area = (area * lum / total) / area */
        s->tri_light_pdf[s->light_tri[k]] = (float)(luminance(m->ke) / total);
        (void)area;
    }
    if (s->nlights) s->light_cdf[s->nlights - 1] = 1.0f;
    free(acc);
    s->light_power = total;
    if (s->has_env && s->nlights) s->p_env = 0.5f;
    else s->p_env = s->has_env ? 1.0f : 0.0f;
    return 0;
}
