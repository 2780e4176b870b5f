/* pathtracer: renders an OBJ scene whose materials are liblayered stacks.
 *
 *   pathtracer [options] scene.obj [materials.json]
 *
 * Exit status: 0 success; 1 bad input or usage (the message names the file and line); 2 the
 * image was written but some library calls failed (see the message). */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "pt.h"

static void usage(FILE *f) {
    fprintf(f,
            "usage: pathtracer [options] scene.obj [materials.json]\n"
            "\n"
            "Path-traces an OBJ/MTL scene (next-event estimation + MIS); materials named in the\n"
            "JSON file are liblayered stacks, the others diffuse with their MTL Kd.\n"
            "\n"
            "  --spp N            samples per pixel (default 16; with --time: the maximum)\n"
            "  --time SECONDS     equal-time rendering: as many samples per pixel as fit\n"
            "  --width W          image width (default 320)\n"
            "  --height H         image height (default 240)\n"
            "  --seed S           random seed (default 1); same seed => same image\n"
            "  --threads N        worker threads (default: all CPUs); does not change the image\n"
            "  --estimator NAME   layered estimator of every material: unidirectional (ours),\n"
            "                     bidirectional (GHZ18 baseline), random_walk (pbrt-v4\n"
            "                     baseline) or approximate\n"
            "  --out FILE         output stem: writes FILE.png and FILE.pfm (default out/render)\n"
            "  --reference FILE   PFM to compare with: prints MSE and relative MSE\n"
            "  --camera X,Y,Z,TX,TY,TZ,FOV  eye, target and vertical field of view in degrees\n"
            "                     (default: looks at the scene's bounding box along -z)\n"
            "  --env R[,G,B]      constant environment radiance (default none)\n"
            "  --exposure EV      PNG exposure in stops (default 0)\n"
            "  --max-depth N      safety cap on path length (default 256; roulette ends paths)\n"
            "  --lambert          preview: shade everything as Lambertian Kd (no library calls)\n"
            "  --quiet            no progress bar\n"
            "  --help\n");
}

static int parse_long(const char *s, long lo, long hi, long *out) {
    char *end;
    errno = 0;
    long v = strtol(s, &end, 10);
    if (end == s || *end || errno || v < lo || v > hi) return -1;
    *out = v;
    return 0;
}

static int parse_double(const char *s, double *out) {
    char *end;
    errno = 0;
    double v = strtod(s, &end);
    if (end == s || *end || errno || !isfinite(v)) return -1;
    *out = v;
    return 0;
}

/* Comma-separated floats: exactly n, or (when allow1) one value repeated. */
static int parse_list(const char *s, float *out, int n, int allow1) {
    char buf[512];
    if (strlen(s) >= sizeof buf) return -1;
    strcpy(buf, s);
    int k = 0;
    char *save = NULL;
    for (char *t = strtok_r(buf, ",", &save); t; t = strtok_r(NULL, ",", &save)) {
        double v;
        if (k == n || parse_double(t, &v)) return -1;
        out[k++] = (float)v;
    }
    if (k == 1 && allow1) {
        for (int i = 1; i < n; i++) out[i] = out[0];
        return 0;
    }
    return k == n ? 0 : -1;
}

static int die(const char *fmt, const char *a) {
    fprintf(stderr, "pathtracer: error: ");
    fprintf(stderr, fmt, a);
    fprintf(stderr, "\n");
    return 1;
}

int main(int argc, char **argv) {
    Options o;
    memset(&o, 0, sizeof o);
    o.width = 320;
    o.height = 240;
    o.spp = 16;
    o.seed = 1;
    o.max_depth = 256;
    long ncpu = sysconf(_SC_NPROCESSORS_ONLN);
    o.threads = ncpu > 0 ? (int)ncpu : 1;
    const char *out = "out/render", *reference = NULL, *obj = NULL, *json = NULL;
    int have_camera = 0, spp_given = 0, estimator = -1;
    float exposure = 0.0f, cam[7], env[3];
    Scene scene;
    memset(&scene, 0, sizeof scene);

    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        long l;
        double d;
        if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
            usage(stdout);
            return 0;
        } else if (strcmp(a, "--lambert") == 0) {
            o.lambert = 1;
            continue;
        } else if (strcmp(a, "--quiet") == 0) {
            o.quiet = 1;
            continue;
        } else if (a[0] != '-' || a[1] == '\0') {
            if (!obj) obj = a;
            else if (!json) json = a;
            else return die("unexpected argument '%s' (see --help)", a);
            continue;
        }
        static const char *const valued[] = {"--spp", "--time", "--width", "--height", "--seed",
                                             "--threads", "--estimator", "--out", "--reference",
                                             "--camera", "--env", "--exposure", "--max-depth"};
        int known = 0;
        for (size_t k = 0; k < sizeof valued / sizeof valued[0]; k++) known |= strcmp(a, valued[k]) == 0;
        if (!known) return die("unknown option '%s' (see --help)", a);
        if (!v) return die("option %s needs a value (see --help)", a);
        i++;
        if (strcmp(a, "--spp") == 0) {
            if (parse_long(v, 1, 1 << 24, &l)) return die("--spp: expected a positive integer, got '%s'", v);
            o.spp = (int)l;
            spp_given = 1;
        } else if (strcmp(a, "--time") == 0) {
            if (parse_double(v, &d) || d <= 0) return die("--time: expected seconds > 0, got '%s'", v);
            o.time_budget = d;
        } else if (strcmp(a, "--width") == 0) {
            if (parse_long(v, 1, 16384, &l)) return die("--width: expected 1..16384, got '%s'", v);
            o.width = (int)l;
        } else if (strcmp(a, "--height") == 0) {
            if (parse_long(v, 1, 16384, &l)) return die("--height: expected 1..16384, got '%s'", v);
            o.height = (int)l;
        } else if (strcmp(a, "--seed") == 0) {
            char *end;
            errno = 0;
            unsigned long long s = strtoull(v, &end, 0);
            if (end == v || *end || errno || v[0] == '-') return die("--seed: expected an unsigned integer, got '%s'", v);
            o.seed = (uint64_t)s;
        } else if (strcmp(a, "--threads") == 0) {
            if (parse_long(v, 1, 1024, &l)) return die("--threads: expected 1..1024, got '%s'", v);
            o.threads = (int)l;
        } else if (strcmp(a, "--estimator") == 0) {
            if (strcmp(v, "unidirectional") == 0) estimator = LAYERED_ESTIMATOR_UNIDIRECTIONAL;
            else if (strcmp(v, "bidirectional") == 0) estimator = LAYERED_ESTIMATOR_BIDIRECTIONAL;
            else if (strcmp(v, "random_walk") == 0) estimator = LAYERED_ESTIMATOR_RANDOM_WALK;
            else if (strcmp(v, "approximate") == 0) estimator = LAYERED_ESTIMATOR_APPROXIMATE;
            else
                return die("--estimator: unknown estimator '%s' (expected unidirectional, bidirectional, "
                           "random_walk or approximate)", v);
        } else if (strcmp(a, "--out") == 0) {
            out = v;
        } else if (strcmp(a, "--reference") == 0) {
            reference = v;
        } else if (strcmp(a, "--camera") == 0) {
            if (parse_list(v, cam, 7, 0) || !(cam[6] > 0 && cam[6] < 180))
                return die("--camera: expected X,Y,Z,TX,TY,TZ,FOV (FOV in (0, 180)), got '%s'", v);
            have_camera = 1;
        } else if (strcmp(a, "--env") == 0) {
            if (parse_list(v, env, 3, 1) || env[0] < 0 || env[1] < 0 || env[2] < 0)
                return die("--env: expected R[,G,B] >= 0, got '%s'", v);
            scene.env = v3(env[0], env[1], env[2]);
            scene.has_env = env[0] > 0 || env[1] > 0 || env[2] > 0;
        } else if (strcmp(a, "--exposure") == 0) {
            if (parse_double(v, &d) || fabs(d) > 64) return die("--exposure: expected stops, got '%s'", v);
            exposure = (float)d;
        } else if (strcmp(a, "--max-depth") == 0) {
            if (parse_long(v, 1, 100000, &l)) return die("--max-depth: expected a positive integer, got '%s'", v);
            o.max_depth = (int)l;
        } else {
            return die("unknown option '%s' (see --help)", a);
        }
    }
    if (!obj) {
        usage(stderr);
        return 1;
    }
    if (o.time_budget > 0 && !spp_given) o.spp = 0;

    char err[1024];
    if (scene_load_obj(&scene, obj, err, sizeof err) ||
        scene_load_materials(&scene, json, o.lambert, err, sizeof err) ||
        scene_load_textures(&scene, err, sizeof err) || scene_build_lights(&scene, err, sizeof err)) {
        scene_free(&scene);
        return die("%s", err);
    }
    /* --estimator overrides the materials' own choice; then every stack must pass the library's
     * validation before rendering. */
    for (size_t i = 0; i < scene.nmats && estimator >= 0; i++)
        scene.mats[i].layered.estimator = (uint32_t)estimator;
    for (size_t i = 0; i < scene.nmats && !o.lambert; i++) {
        LayeredError e;
        memset(&e, 0, sizeof e);
        LayeredStatus st = layered_validate(&scene.mats[i].layered, &e);
        if (st != LAYERED_STATUS_OK) {
            snprintf(err, sizeof err, "material '%s' is invalid: %s (%s)", scene.mats[i].name,
                     e.message, layered_status_str(st));
            scene_free(&scene);
            return die("%s", err);
        }
    }
    if (scene.nlights == 0 && !scene.has_env)
        fprintf(stderr, "pathtracer: warning: the scene has no emitter (no MTL material with Ke > 0 "
                        "on a triangle of non-zero area, and no --env): the image will be black\n");
    vec3 lo = v3(INFINITY, INFINITY, INFINITY), hi = vscale(lo, -1.0f);
    for (size_t i = 0; i < scene.npos; i++) {
        vec3 p = load3(&scene.pos[3 * i]);
        lo = v3(fminf(lo.x, p.x), fminf(lo.y, p.y), fminf(lo.z, p.z));
        hi = v3(fmaxf(hi.x, p.x), fmaxf(hi.y, p.y), fmaxf(hi.z, p.z));
    }
    scene.bmin = lo;
    scene.bmax = hi;
    scene.eps = 1e-5f * fmaxf(1e-3f, vlen(vsub(hi, lo)));
    if (have_camera) {
        o.cam_pos = v3(cam[0], cam[1], cam[2]);
        o.cam_target = v3(cam[3], cam[4], cam[5]);
        o.fov_deg = cam[6];
    } else {
        vec3 c = vscale(vadd(lo, hi), 0.5f);
        float r = 0.5f * vlen(vsub(hi, lo));
        o.fov_deg = 40.0f;
        o.cam_target = c;
        o.cam_pos = vadd(c, v3(0, 0, 1.15f * r / tanf(20.0f * 3.14159265f / 180.0f)));
    }
    if (vlen(vsub(o.cam_target, o.cam_pos)) <= 0) {
        scene_free(&scene);
        return die("%s", "--camera: eye and target coincide");
    }

    RenderResult r;
    memset(&r, 0, sizeof r);
    if (render(&scene, &o, &r, err, sizeof err)) {
        free(r.rgb);
        scene_free(&scene);
        return die("%s", err);
    }

    /* Outputs: <stem>.png and <stem>.pfm */
    size_t n = strlen(out);
    char *stem = malloc(n + 5);
    memcpy(stem, out, n + 1);
    if (n > 4 && (strcmp(stem + n - 4, ".png") == 0 || strcmp(stem + n - 4, ".pfm") == 0))
        stem[n - 4] = '\0';
    char *png = malloc(strlen(stem) + 5), *pfm = malloc(strlen(stem) + 5);
    sprintf(png, "%s.png", stem);
    sprintf(pfm, "%s.pfm", stem);
    int rc = 0;
    if (write_png(png, o.width, o.height, r.rgb, exposure, err, sizeof err) ||
        write_pfm(pfm, o.width, o.height, r.rgb, err, sizeof err)) {
        die("%s", err);
        rc = 1;
    }
    if (rc == 0) {
        printf("rendered %dx%d, %d spp, %d thread%s, in %.3f s (%.3f Mpaths/s): %s %s\n", o.width,
               o.height, r.spp, o.threads, o.threads == 1 ? "" : "s", r.seconds,
               r.seconds > 0 ? r.paths / r.seconds * 1e-6 : 0.0, png, pfm);
    }
    if (rc == 0 && reference) {
        int rw, rh;
        float *ref = NULL;
        if (read_pfm(reference, &rw, &rh, &ref, err, sizeof err)) {
            die("%s", err);
            rc = 1;
        } else if (rw != o.width || rh != o.height) {
            fprintf(stderr, "pathtracer: error: reference %s is %dx%d, the render %dx%d\n",
                    reference, rw, rh, o.width, o.height);
            rc = 1;
        } else {
            double mse = 0, rel = 0;
            size_t m = (size_t)rw * rh * 3;
            for (size_t i = 0; i < m; i++) {
                double dlt = (double)r.rgb[i] - ref[i];
                mse += dlt * dlt;
                rel += dlt * dlt / ((double)ref[i] * ref[i] + 1e-2);
            }
            printf("MSE %.6e  relMSE %.6e  (vs %s)\n", mse / m, rel / m, reference);
        }
        free(ref);
    }
    if (r.nonfinite) {
        fprintf(stderr, "pathtracer: warning: %llu non-finite path samples were dropped\n",
                (unsigned long long)r.nonfinite);
    }
    if (r.lib_errors) {
        fprintf(stderr, "pathtracer: error: %llu library calls failed (first: %s returned %s); "
                        "those were shaded black\n",
                (unsigned long long)r.lib_errors, r.first_call, layered_status_str(r.first_status));
        if (rc == 0) rc = 2;
    }
    free(stem);
    free(png);
    free(pfm);
    free(r.rgb);
    scene_free(&scene);
    return rc;
}
