/* OBJ + MTL reader. Supports v, vt, vn, f (polygons fan-triangulated; v, v/t, v//n, v/t/n;
 * negative = relative indices), usemtl, mtllib; in MTL: newmtl, Kd, Ke, map_Kd, map_Bump / bump /
 * norm (read as tangent-space normal maps). Other statements are ignored. Malformed input (bad
 * numbers, NaN/Inf, indices out of range, missing arguments, undefined materials) is rejected
 * with "file:line: message"; nothing here aborts. */
#define _POSIX_C_SOURCE 200809L
#include <ctype.h>
#include <errno.h>
#include <limits.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "pt.h"

/* ---- file and path helpers (declared in pt.h, used by every file) ------------------------ */

char *pt_strdup(const char *s) {
    size_t n = strlen(s) + 1;
    char *r = malloc(n);
    if (r) memcpy(r, s, n);
    return r;
}

char *read_file(const char *path, size_t *len, char *err, size_t errlen) {
    FILE *f = fopen(path, "rb");
    if (!f) {
        snprintf(err, errlen, "%s: cannot open: %s", path, strerror(errno));
        return NULL;
    }
    size_t cap = 1 << 16, n = 0;
    char *buf = malloc(cap + 1);
    while (buf) {
        size_t got = fread(buf + n, 1, cap - n, f);
        n += got;
        if (n < cap) break;
        cap *= 2;
        char *nb = realloc(buf, cap + 1);
        if (!nb) {
            free(buf);
            buf = NULL;
        } else {
            buf = nb;
        }
    }
    int bad = ferror(f);
    fclose(f);
    if (!buf || bad) {
        free(buf);
        snprintf(err, errlen, "%s: read error", path);
        return NULL;
    }
    buf[n] = '\0';
    *len = n;
    return buf;
}

char *dir_of(const char *path) {
    const char *slash = strrchr(path, '/');
    size_t n = slash ? (size_t)(slash - path) + 1 : 0;
    char *r = malloc(n + 1);
    if (!r) return NULL;
    memcpy(r, path, n);
    r[n] = '\0';
    return r;
}

char *join_path(const char *dir, const char *file) {
    if (file[0] == '/') return pt_strdup(file);
    size_t a = strlen(dir), b = strlen(file);
    char *r = malloc(a + b + 1);
    if (!r) return NULL;
    memcpy(r, dir, a);
    memcpy(r + a, file, b + 1);
    return r;
}

static int grow(void **p, size_t *cap, size_t need, size_t elem) {
    if (need <= *cap) return 1;
    size_t nc = *cap ? *cap : 64;
    while (nc < need) {
        if (nc > SIZE_MAX / 2 / elem) return 0;
        nc *= 2;
    }
    void *np = realloc(*p, nc * elem);
    if (!np) return 0;
    *p = np;
    *cap = nc;
    return 1;
}

/* ---- line tokenizer ------------------------------------------------------------------------- */

#define MAX_TOKENS 256

typedef struct {
    const char *file;
    int line;
    char *err;
    size_t errlen;
} Ctx;

static int fail(Ctx *c, const char *fmt, ...) {
    char msg[400];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    snprintf(c->err, c->errlen, "%s:%d: %s", c->file, c->line, msg);
    return -1;
}

/* Splits `line` (modified in place) at whitespace; drops a '#' comment. Returns the token count,
 * or -1 if the line has more than MAX_TOKENS tokens. */
static int tokenize(char *line, char **tok) {
    int n = 0;
    char *p = line;
    for (;;) {
        while (*p == ' ' || *p == '\t' || *p == '\r' || *p == '\f' || *p == '\v') p++;
        if (*p == '\0' || *p == '#') break;
        if (n == MAX_TOKENS) return -1;
        tok[n++] = p;
        while (*p && *p != ' ' && *p != '\t' && *p != '\r' && *p != '\f' && *p != '\v' && *p != '#')
            p++;
        if (*p == '#') {
            *p = '\0';
            break;
        }
        if (*p) *p++ = '\0';
    }
    return n;
}

static int parse_float(Ctx *c, const char *tok, float *out) {
    char *end;
    errno = 0;
    double d = strtod(tok, &end);
    if (end == tok || *end != '\0') return fail(c, "invalid number '%s'", tok);
    if (!isfinite(d) || fabs(d) > 3.0e38) return fail(c, "number '%s' is not finite", tok);
    *out = (float)d;
    return 0;
}

static int parse_floats(Ctx *c, char **tok, int ntok, int min, int max, float *out,
                        const char *what) {
    if (ntok < min || ntok > max) {
        if (min == max) return fail(c, "'%s' needs %d numbers, got %d", what, min, ntok);
        return fail(c, "'%s' needs %d to %d numbers, got %d", what, min, max, ntok);
    }
    for (int i = 0; i < ntok; i++)
        if (parse_float(c, tok[i], &out[i])) return -1;
    return 0;
}

/* ---- materials ------------------------------------------------------------------------------ */

static int find_material(Scene *s, const char *name) {
    for (size_t i = 0; i < s->nmats; i++)
        if (strcmp(s->mats[i].name, name) == 0) return (int)i;
    return -1;
}

static int add_material(Scene *s, const char *name) {
    if (!grow((void **)&s->mats, &s->cap_mats, s->nmats + 1, sizeof(Material))) return -1;
    Material *m = &s->mats[s->nmats];
    memset(m, 0, sizeof *m);
    m->name = pt_strdup(name);
    if (!m->name) return -1;
    m->kd = v3(0.8f, 0.8f, 0.8f);
    m->map_kd = -1;
    m->map_norm = -1;
    return (int)s->nmats++;
}

int scene_add_texture(Scene *s, const char *dir, const char *file, const char *origin, char *err,
                      size_t errlen) {
    char *path = join_path(dir, file);
    if (!path) {
        snprintf(err, errlen, "out of memory");
        return -1;
    }
    for (size_t i = 0; i < s->ntex; i++)
        if (strcmp(s->tex[i].path, path) == 0) {
            free(path);
            return (int)i;
        }
    if (!grow((void **)&s->tex, &s->cap_tex, s->ntex + 1, sizeof(Texture))) {
        free(path);
        snprintf(err, errlen, "out of memory");
        return -1;
    }
    Texture *t = &s->tex[s->ntex];
    memset(t, 0, sizeof *t);
    t->path = path;
    t->origin = pt_strdup(origin);
    return (int)s->ntex++;
}

static int parse_mtl(Scene *s, const char *path, char *err, size_t errlen) {
    size_t len;
    char *text = read_file(path, &len, err, errlen);
    if (!text) return -1;
    char *dir = dir_of(path);
    Ctx c = {path, 0, err, errlen};
    int cur = -1, rc = 0;
    char *tok[MAX_TOKENS];
    char *line = text;
    while (rc == 0 && line && line < text + len) {
        char *nl = strchr(line, '\n');
        if (nl) *nl = '\0';
        c.line++;
        if (strlen(line) != (size_t)((nl ? nl : text + len) - line)) {
            rc = fail(&c, "NUL byte in the file");
            break;
        }
        int n = tokenize(line, tok);
        if (n < 0) {
            rc = fail(&c, "too many tokens");
        } else if (n == 0) {
        } else if (strcmp(tok[0], "newmtl") == 0) {
            if (n != 2) {
                rc = fail(&c, "'newmtl' needs one name");
            } else {
                cur = find_material(s, tok[1]);
                if (cur >= 0 && s->mats[cur].defined) {
                    rc = fail(&c, "material '%s' defined twice", tok[1]);
                } else {
                    if (cur < 0) cur = add_material(s, tok[1]);
                    if (cur < 0) rc = fail(&c, "out of memory");
                    else s->mats[cur].defined = 1;
                }
            }
        } else if (cur < 0) {
            rc = fail(&c, "'%s' before any 'newmtl'", tok[0]);
        } else if (strcmp(tok[0], "Kd") == 0 || strcmp(tok[0], "Ke") == 0) {
            float v[3];
            if (parse_floats(&c, tok + 1, n - 1, 1, 3, v, tok[0])) {
                rc = -1;
            } else {
                if (n == 2) v[1] = v[2] = v[0];
                else if (n == 3) rc = fail(&c, "'%s' needs 1 or 3 numbers, got 2", tok[0]);
                for (int i = 0; rc == 0 && i < 3; i++) {
                    if (v[i] < 0.0f) rc = fail(&c, "'%s' must not be negative", tok[0]);
                    else if (tok[0][1] == 'd' && v[i] > 1.0f)
                        rc = fail(&c, "'Kd' must lie in [0, 1] (a reflectance)");
                }
                if (rc == 0) {
                    if (tok[0][1] == 'd') s->mats[cur].kd = v3(v[0], v[1], v[2]);
                    else s->mats[cur].ke = v3(v[0], v[1], v[2]);
                }
            }
        } else if (strcmp(tok[0], "map_Kd") == 0 || strcmp(tok[0], "map_Bump") == 0 ||
                   strcmp(tok[0], "map_bump") == 0 || strcmp(tok[0], "bump") == 0 ||
                   strcmp(tok[0], "norm") == 0) {
            /* Options (-bm 1, -o u v, ...) come before the file name: take the last token. */
            if (n < 2 || tok[n - 1][0] == '-') {
                rc = fail(&c, "'%s' needs a file name", tok[0]);
            } else {
                char origin[512];
                snprintf(origin, sizeof origin, "%s:%d", path, c.line);
                int id = scene_add_texture(s, dir, tok[n - 1], origin, err, errlen);
                if (id < 0) rc = -1;
                else if (strcmp(tok[0], "map_Kd") == 0) s->mats[cur].map_kd = id;
                else s->mats[cur].map_norm = id;
            }
        }
        /* Ka, Ks, Ns, Ni, d, Tr, illum, ...: not used by this host. */
        line = nl ? nl + 1 : NULL;
    }
    free(dir);
    free(text);
    return rc;
}

/* ---- OBJ ------------------------------------------------------------------------------------ */

/* Resolves a 1-based (or negative, relative) OBJ index against `count` elements. */
static int resolve_index(Ctx *c, const char *tok, size_t count, const char *what, int32_t *out) {
    char *end;
    errno = 0;
    long v = strtol(tok, &end, 10);
    if (end == tok || *end != '\0' || errno == ERANGE)
        return fail(c, "invalid %s index '%s'", what, tok);
    long idx = v > 0 ? v - 1 : (long)count + v;
    if (v == 0 || idx < 0 || (size_t)idx >= count || idx > INT32_MAX)
        return fail(c, "%s index %ld out of range (%zu %s defined so far)", what, v, count,
                    what);
    *out = (int32_t)idx;
    return 0;
}

static int parse_face_vertex(Ctx *c, Scene *s, char *tok, int32_t out[3]) {
    char *parts[3] = {tok, NULL, NULL};
    char *slash = strchr(tok, '/');
    if (slash) {
        *slash = '\0';
        parts[1] = slash + 1;
        slash = strchr(parts[1], '/');
        if (slash) {
            *slash = '\0';
            parts[2] = slash + 1;
            if (strchr(parts[2], '/')) return fail(c, "bad face vertex (too many '/')");
        }
    }
    out[0] = out[1] = out[2] = -1;
    if (resolve_index(c, parts[0], s->npos, "vertex", &out[0])) return -1;
    if (parts[1] && parts[1][0] && resolve_index(c, parts[1], s->nuv, "texcoord", &out[1]))
        return -1;
    if (parts[1] && !parts[1][0] && !parts[2]) return fail(c, "bad face vertex (empty texcoord)");
    if (parts[2] && (!parts[2][0] || resolve_index(c, parts[2], s->nnrm, "normal", &out[2]))) {
        if (!parts[2][0]) return fail(c, "bad face vertex (empty normal index)");
        return -1;
    }
    return 0;
}

int scene_load_obj(Scene *s, const char *path, char *err, size_t errlen) {
    size_t len;
    char *text = read_file(path, &len, err, errlen);
    if (!text) return -1;
    char *dir = dir_of(path);
    Ctx c = {path, 0, err, errlen};
    int rc = 0, cur = -1, warned_unknown = 0;
    char *tok[MAX_TOKENS];
    int32_t fv[MAX_TOKENS][3];
    char *line = text;
    while (rc == 0 && line && line < text + len) {
        char *nl = strchr(line, '\n');
        if (nl) *nl = '\0';
        c.line++;
        if (strlen(line) != (size_t)((nl ? nl : text + len) - line)) {
            rc = fail(&c, "NUL byte in the file (not a text OBJ?)");
            break;
        }
        int n = tokenize(line, tok);
        if (n < 0) {
            rc = fail(&c, "too many tokens (at most %d per line)", MAX_TOKENS);
        } else if (n == 0) {
        } else if (strcmp(tok[0], "v") == 0) {
            float v[7];
            /* x y z [w] or x y z r g b (vertex colours are ignored) */
            if (parse_floats(&c, tok + 1, n - 1, 3, 6, v, "v")) rc = -1;
            else if (!grow((void **)&s->pos, &s->cap_pos, s->npos + 1, 3 * sizeof(float)))
                rc = fail(&c, "out of memory");
            else memcpy(&s->pos[3 * s->npos++], v, 3 * sizeof(float));
        } else if (strcmp(tok[0], "vt") == 0) {
            float v[3] = {0, 0, 0};
            if (parse_floats(&c, tok + 1, n - 1, 1, 3, v, "vt")) rc = -1;
            else if (!grow((void **)&s->uv, &s->cap_uv, s->nuv + 1, 2 * sizeof(float)))
                rc = fail(&c, "out of memory");
            else memcpy(&s->uv[2 * s->nuv++], v, 2 * sizeof(float));
        } else if (strcmp(tok[0], "vn") == 0) {
            float v[3];
            if (parse_floats(&c, tok + 1, n - 1, 3, 3, v, "vn")) rc = -1;
            else if (!grow((void **)&s->nrm, &s->cap_nrm, s->nnrm + 1, 3 * sizeof(float)))
                rc = fail(&c, "out of memory");
            else memcpy(&s->nrm[3 * s->nnrm++], v, 3 * sizeof(float));
        } else if (strcmp(tok[0], "f") == 0) {
            if (n < 4) {
                rc = fail(&c, "a face needs at least 3 vertices, got %d", n - 1);
                break;
            }
            for (int i = 1; rc == 0 && i < n; i++) rc = parse_face_vertex(&c, s, tok[i], fv[i - 1]);
            if (rc) break;
            if (cur < 0) {
                cur = find_material(s, "(default)");
                if (cur < 0) cur = add_material(s, "(default)");
                if (cur < 0) {
                    rc = fail(&c, "out of memory");
                    break;
                }
                s->mats[cur].defined = 1;
            }
            for (int i = 2; i < n - 1; i++) {
                if (!grow((void **)&s->tris, &s->cap_tris, s->ntris + 1, sizeof(Tri))) {
                    rc = fail(&c, "out of memory");
                    break;
                }
                Tri *t = &s->tris[s->ntris++];
                for (int k = 0; k < 3; k++) {
                    int j = k == 0 ? 0 : (k == 1 ? i - 1 : i);
                    t->v[k] = fv[j][0];
                    t->t[k] = fv[j][1];
                    t->n[k] = fv[j][2];
                }
                t->mat = cur;
            }
        } else if (strcmp(tok[0], "usemtl") == 0) {
            if (n != 2) {
                rc = fail(&c, "'usemtl' needs one material name");
            } else {
                cur = find_material(s, tok[1]);
                if (cur < 0) cur = add_material(s, tok[1]);
                if (cur < 0) rc = fail(&c, "out of memory");
                else if (!s->mats[cur].used_line) s->mats[cur].used_line = c.line;
            }
        } else if (strcmp(tok[0], "mtllib") == 0) {
            if (n < 2) rc = fail(&c, "'mtllib' needs a file name");
            for (int i = 1; rc == 0 && i < n; i++) {
                char *p = join_path(dir, tok[i]);
                if (!p) {
                    rc = fail(&c, "out of memory");
                } else {
                    char sub[512];
                    if (parse_mtl(s, p, sub, sizeof sub)) rc = fail(&c, "in mtllib: %s", sub);
                    free(p);
                }
            }
        } else if (strcmp(tok[0], "o") == 0 || strcmp(tok[0], "g") == 0 ||
                   strcmp(tok[0], "s") == 0) {
            /* grouping and smoothing groups: not needed */
        } else if (!warned_unknown) {
            fprintf(stderr, "pathtracer: warning: %s:%d: ignoring '%s' (and other unsupported "
                            "statements)\n", path, c.line, tok[0]);
            warned_unknown = 1;
        }
        line = nl ? nl + 1 : NULL;
    }
    if (rc == 0) {
        for (size_t i = 0; i < s->nmats; i++) {
            if (!s->mats[i].defined) {
                c.line = s->mats[i].used_line;
                rc = fail(&c, "usemtl '%s': no such material in the mtllib files", s->mats[i].name);
                break;
            }
        }
    }
    if (rc == 0 && s->ntris == 0) {
        snprintf(err, errlen, "%s: no faces", path);
        rc = -1;
    }
    free(dir);
    free(text);
    return rc;
}

void scene_free(Scene *s) {
    free(s->pos);
    free(s->uv);
    free(s->nrm);
    free(s->tris);
    for (size_t i = 0; i < s->nmats; i++) free(s->mats[i].name);
    free(s->mats);
    for (size_t i = 0; i < s->ntex; i++) {
        free(s->tex[i].path);
        free(s->tex[i].origin);
        free(s->tex[i].texels);
    }
    free(s->tex);
    free(s->light_tri);
    free(s->light_cdf);
    free(s->tri_light_pdf);
    memset(s, 0, sizeof *s);
}
