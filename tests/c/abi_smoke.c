/* ABI smoke test, built by tests/c_header.rs as C99 and as C++11 and linked against
 * liblayered.a. Calls the C API on a two-layer material (rough dielectric over a Lambertian
 * base) and prints one result per line ("key values..."); the Rust test parses the output and
 * compares it with the same calls made from Rust. Exit code 0 means every call returned what
 * it should. */
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "layered.h"

#define NUM_SEEDS 16

static int failures = 0;

static void expect(int ok, const char *what) {
    if (!ok) {
        fprintf(stderr, "FAILED: %s\n", what);
        failures++;
    }
}

/* Albedo texture: a constant, counting its calls through the user pointer. */
static void albedo_texture(void *user, const LayeredTextureQuery *query, float *out) {
    unsigned *calls = (unsigned *)user;
    *calls += 1;
    out[0] = query->texture == 7 ? 0.8f : -1.0f;
    out[1] = 0.6f;
    out[2] = 0.4f;
    out[3] = 1.0f;
}

static void two_layers(LayeredMaterial *m) {
    layered_material_init(m);
    m->num_layers = 2;
    m->layers[0].kind = LAYERED_LAYER_KIND_DIELECTRIC;
    m->layers[0].ior.value[0] = 1.5f;
    m->layers[0].alpha_u.value[0] = 0.2f;
    m->layers[0].alpha_v.value[0] = 0.2f;
    m->layers[1].kind = LAYERED_LAYER_KIND_DIFFUSE;
    m->layers[1].albedo.value[0] = 0.8f;
    m->layers[1].albedo.value[1] = 0.6f;
    m->layers[1].albedo.value[2] = 0.4f;
}

static void print_error(const char *key, unsigned status, const LayeredError *e) {
    printf("%s %u %u %d %s %d\n", key, status, (unsigned)e->status, (int)e->layer,
           e->field ? e->field : "(null)", e->message[0] != 0);
}

int main(void) {
    static LayeredMaterial m, textured, bad;
    const float wi[3] = {0.3f, -0.2f, 0.9f};
    const float wo[3] = {-0.4f, 0.1f, 0.8f};
    LayeredShadingPoint point;
    LayeredError error;
    LayeredEvalStats stats;
    unsigned calls = 0;
    unsigned status;
    uint64_t seed;

    memset(&point, 0, sizeof point);
    point.uv[0] = 0.25f;
    point.uv[1] = 0.5f;

    printf("version %u\n", (unsigned)layered_version());
    printf("abi_version %u %u\n", (unsigned)layered_abi_version(), (unsigned)LAYERED_ABI_VERSION);
    printf("status_str_ok %s\n", layered_status_str(LAYERED_STATUS_OK));
    printf("status_str_unknown %d\n", layered_status_str(9999) != NULL);

    /* Layout of every struct, compared with Rust's. */
    printf("layout sizeof_material %zu\n", sizeof(LayeredMaterial));
    printf("layout sizeof_layer %zu\n", sizeof(LayeredLayer));
    printf("layout sizeof_param %zu\n", sizeof(LayeredParam));
    printf("layout sizeof_error %zu\n", sizeof(LayeredError));
    printf("layout sizeof_sample %zu\n", sizeof(LayeredSample));
    printf("layout sizeof_stats %zu\n", sizeof(LayeredEvalStats));
    printf("layout sizeof_point %zu\n", sizeof(LayeredShadingPoint));
    printf("layout sizeof_query %zu\n", sizeof(LayeredTextureQuery));
    printf("layout material_flags %zu\n", offsetof(LayeredMaterial, flags));
    printf("layout material_texture_fn %zu\n", offsetof(LayeredMaterial, texture_fn));
    printf("layout material_texture_user %zu\n", offsetof(LayeredMaterial, texture_user));
    printf("layout material_layers %zu\n", offsetof(LayeredMaterial, layers));
    printf("layout layer_normal_map %zu\n", offsetof(LayeredLayer, normal_map));
    printf("layout layer_g %zu\n", offsetof(LayeredLayer, g));
    printf("layout layer_phase %zu\n", offsetof(LayeredLayer, phase));
    printf("layout layer_sggx_offdiag %zu\n", offsetof(LayeredLayer, sggx_offdiag));
    printf("layout error_field %zu\n", offsetof(LayeredError, field));
    printf("layout error_message %zu\n", offsetof(LayeredError, message));
    printf("layout sample_pdf %zu\n", offsetof(LayeredSample, pdf));
    printf("layout stats_vertices %zu\n", offsetof(LayeredEvalStats, vertices));
    printf("layout stats_std_error %zu\n", offsetof(LayeredEvalStats, std_error));
    printf("layout query_primitive_id %zu\n", offsetof(LayeredTextureQuery, primitive_id));
    printf("layout point_primitive_id %zu\n", offsetof(LayeredShadingPoint, primitive_id));

    two_layers(&m);
    expect(m.struct_size == sizeof(LayeredMaterial), "struct_size");
    status = (unsigned)layered_validate(&m, &error);
    printf("validate %u\n", status);
    expect(status == LAYERED_STATUS_OK, "validate");

    /* Errors cross the boundary with their layer and field. */
    bad = m;
    bad.struct_size -= 1;
    status = (unsigned)layered_validate(&bad, &error);
    print_error("error_struct_size", status, &error);
    bad = m;
    bad.layers[0].ior.value[0] = -1.0f;
    status = (unsigned)layered_validate(&bad, &error);
    print_error("error_ior", status, &error);
    bad = m;
    bad.layers[1].albedo.texture = 3;
    status = (unsigned)layered_validate(&bad, &error);
    print_error("error_texture", status, &error);
    status = (unsigned)layered_validate(NULL, &error);
    printf("error_null %u\n", status);

    for (seed = 0; seed < NUM_SEEDS; seed++) {
        float f[3] = {-1.0f, -1.0f, -1.0f};
        float pdf = -1.0f;
        LayeredSample s;
        status = (unsigned)layered_eval(&m, &point, wi, wo, seed, f);
        expect(status == LAYERED_STATUS_OK, "eval");
        printf("eval %u %.9g %.9g %.9g\n", (unsigned)seed, f[0], f[1], f[2]);
        memset(&s, 0, sizeof s);
        status = (unsigned)layered_sample(&m, &point, wi, seed, &s);
        expect(status == LAYERED_STATUS_OK, "sample");
        printf("sample %u %.9g %.9g %.9g %.9g %.9g %.9g %.9g %u\n", (unsigned)seed, s.wo[0],
               s.wo[1], s.wo[2], s.weight[0], s.weight[1], s.weight[2], s.pdf,
               (unsigned)s.flags);
        {
            /* The same walk with the caller's first three numbers. */
            const float u[3] = {0.0625f * (float)seed, 0.5f, 0.75f};
            memset(&s, 0, sizeof s);
            status = (unsigned)layered_sample_ex(&m, &point, wi, seed, u, &s);
            expect(status == LAYERED_STATUS_OK, "sample_ex");
            printf("sample_ex %u %.9g %.9g %.9g %.9g %.9g %.9g %.9g %u\n", (unsigned)seed,
                   s.wo[0], s.wo[1], s.wo[2], s.weight[0], s.weight[1], s.weight[2], s.pdf,
                   (unsigned)s.flags);
        }
        status = (unsigned)layered_pdf(&m, &point, wi, wo, seed, &pdf);
        expect(status == LAYERED_STATUS_OK, "pdf");
        printf("pdf %u %.9g\n", (unsigned)seed, pdf);
    }

    {
        /* The same queries on the material resolved once: the same numbers. */
        LayeredBsdf *bsdf = layered_bsdf_new();
        float f[3] = {-1.0f, -1.0f, -1.0f};
        expect(bsdf != NULL, "bsdf_new");
        status = (unsigned)layered_bsdf_eval(bsdf, wi, wo, 0, f);
        printf("bsdf_unresolved %u\n", status);
        status = (unsigned)layered_bsdf_resolve(bsdf, &m, &point);
        expect(status == LAYERED_STATUS_OK, "bsdf_resolve");
        for (seed = 0; seed < NUM_SEEDS; seed++) {
            const float u[3] = {0.0625f * (float)seed, 0.5f, 0.75f};
            float pdf = -1.0f;
            LayeredSample s;
            status = (unsigned)layered_bsdf_eval(bsdf, wi, wo, seed, f);
            expect(status == LAYERED_STATUS_OK, "bsdf_eval");
            printf("bsdf_eval %u %.9g %.9g %.9g\n", (unsigned)seed, f[0], f[1], f[2]);
            memset(&s, 0, sizeof s);
            status = (unsigned)layered_bsdf_sample(bsdf, wi, seed, &s);
            expect(status == LAYERED_STATUS_OK, "bsdf_sample");
            printf("bsdf_sample %u %.9g %.9g %.9g %.9g %.9g %.9g %.9g %u\n", (unsigned)seed,
                   s.wo[0], s.wo[1], s.wo[2], s.weight[0], s.weight[1], s.weight[2], s.pdf,
                   (unsigned)s.flags);
            memset(&s, 0, sizeof s);
            status = (unsigned)layered_bsdf_sample_ex(bsdf, wi, seed, u, &s);
            expect(status == LAYERED_STATUS_OK, "bsdf_sample_ex");
            printf("bsdf_sample_ex %u %.9g %.9g %.9g %.9g %.9g %.9g %.9g %u\n", (unsigned)seed,
                   s.wo[0], s.wo[1], s.wo[2], s.weight[0], s.weight[1], s.weight[2], s.pdf,
                   (unsigned)s.flags);
            status = (unsigned)layered_bsdf_pdf(bsdf, wi, wo, seed, &pdf);
            expect(status == LAYERED_STATUS_OK, "bsdf_pdf");
            printf("bsdf_pdf %u %.9g\n", (unsigned)seed, pdf);
        }
        layered_bsdf_free(bsdf);
    }

    {
        float f[3] = {-1.0f, -1.0f, -1.0f};
        memset(&stats, 0, sizeof stats);
        status = (unsigned)layered_eval_ex(&m, NULL, wi, wo, 42, 4096, f, &stats);
        expect(status == LAYERED_STATUS_OK, "eval_ex");
        printf("eval_ex %.9g %.9g %.9g %.9g %.9g %.9g %u %u\n", f[0], f[1], f[2],
               stats.std_error[0], stats.std_error[1], stats.std_error[2],
               (unsigned)stats.paths, (unsigned)stats.cap_hits);
    }

    /* The same base albedo through a C texture callback. */
    textured = m;
    textured.texture_fn = albedo_texture;
    textured.texture_user = &calls;
    textured.layers[1].albedo.value[0] = -5.0f; /* ignored: the texture is used */
    textured.layers[1].albedo.texture = 7;
    expect(layered_validate(&textured, NULL) == LAYERED_STATUS_OK, "validate textured");
    for (seed = 0; seed < NUM_SEEDS; seed++) {
        float f[3] = {-1.0f, -1.0f, -1.0f};
        status = (unsigned)layered_eval(&textured, &point, wi, wo, seed, f);
        expect(status == LAYERED_STATUS_OK, "eval textured");
        printf("textured_eval %u %.9g %.9g %.9g\n", (unsigned)seed, f[0], f[1], f[2]);
    }
    printf("texture_calls %u\n", calls);

    /* Outputs are untouched on error. */
    {
        float f[3] = {-7.0f, -7.0f, -7.0f};
        const float zero[3] = {0.0f, 0.0f, 0.0f};
        status = (unsigned)layered_eval(&m, NULL, zero, wo, 1, f);
        printf("error_direction %u %.9g %.9g %.9g\n", status, f[0], f[1], f[2]);
    }

    /* A JSON library's texture list: the paths, then NULL, short-buffer and bad-JSON errors. */
    {
        static const char lib[] = "{\"textures\": [\"wood.png\", \"maps/n.png\"],\n"
                                  " \"materials\": {}}";
        static const char bad_list[] = "{\"materials\": {},\n \"textures\": [\"a.png\", 7]}";
        char buf[64];
        uint32_t count = 99;
        const char *p = buf;
        uint32_t i;
        status = (unsigned)layered_json_textures(lib, strlen(lib), buf, sizeof buf, &count, &error);
        printf("json_textures %u %u", status, (unsigned)count);
        for (i = 0; status == LAYERED_STATUS_OK && i < count; i++, p += strlen(p) + 1)
            printf(" %s", p);
        printf("\n");
        status = (unsigned)layered_json_textures(lib, strlen(lib), NULL, sizeof buf, &count, &error);
        printf("json_textures_null %u\n", status);
        count = 99;
        status = (unsigned)layered_json_textures(lib, strlen(lib), buf, 5, &count, &error);
        print_error("json_textures_short", status, &error);
        expect(count == 99, "count untouched on a short buffer");
        status = (unsigned)layered_json_textures(bad_list, strlen(bad_list), buf, sizeof buf,
                                                 &count, &error);
        print_error("json_textures_bad", status, &error);
        printf("json_textures_bad_at %u %u\n", (unsigned)error.line, (unsigned)error.column);
    }

    printf("failures %d\n", failures);
    return failures == 0 ? 0 : 1;
}
