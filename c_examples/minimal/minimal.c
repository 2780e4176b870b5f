/* minimal.c: the smallest complete use of liblayered from C.
 *
 * It describes a two-layer material (a rough clear coat over a diffuse base, with nothing in
 * between), then asks the library the three questions a path tracer asks at every hit:
 *
 *   layered_eval    what is the BSDF value f(wi, wo)?                (light sampling)
 *   layered_sample  pick an outgoing direction, and its weight f|cos|/p (BSDF sampling)
 *   layered_pdf     what is the density of sampling wo from wi?       (MIS weights)
 * and, for a renderer, the same three on a material resolved once per hit (LayeredBsdf).
 *
 * Build and run (after `cargo build --release` at the repository root):
 *
 *   make -C c_examples/minimal run
 */
#include <math.h>
#include <stdio.h>

#include "layered.h" /* the whole API: one header, generated from the Rust sources */

/* Every call returns a status; a real renderer would count failures, this program just stops. */
static int check(LayeredStatus st, const char *what) {
    if (st != LAYERED_STATUS_OK) {
        fprintf(stderr, "%s failed: %s\n", what, layered_status_str(st));
        return 1;
    }
    return 0;
}

int main(void) {
    /* 0. The header and the library must agree on the ABI (struct layouts, field meanings). */
    if (layered_abi_version() != LAYERED_ABI_VERSION) {
        fprintf(stderr, "liblayered ABI %u, built for %u\n", (unsigned)layered_abi_version(),
                (unsigned)LAYERED_ABI_VERSION);
        return 1;
    }

    /* 1. The material descriptor is a plain struct. layered_material_init() fills the defaults
     *    (and `struct_size`, which lets the library detect a header/library mismatch): exterior
     *    IOR 1, the unidirectional estimator, no layers, no textures. */
    LayeredMaterial mat;
    layered_material_init(&mat);

    /* 2. Layers are listed top first. Layer 0: a rough dielectric interface, i.e. a clear coat.
     *    `ior` is the IOR of what lies *below* the interface. Every parameter is a LayeredParam:
     *    a constant `value` (RGB, scalars use value[0]) or a texture id (from 1) resolved by a
     *    callback; `texture` 0 (LAYERED_NO_TEXTURE) means "use the constant", so a literal
     *    `(LayeredParam){{0.8f, 0.3f, 0.1f}}` is a constant. Here we only write values. */
    mat.num_layers = 2;
    LayeredLayer *coat = &mat.layers[0];
    coat->kind = LAYERED_LAYER_KIND_DIELECTRIC;
    coat->ior.value[0] = 1.5f;
    coat->alpha_u.value[0] = 0.1f; /* GGX roughness along the tangent (x)... */
    coat->alpha_v.value[0] = 0.1f; /* ...and along the bitangent (y) */

    /* Layer 1: the opaque base, a Lambertian reflector with an RGB albedo. (A medium layer
     * between the two -- LAYERED_LAYER_KIND_MEDIUM with thickness, sigma_t, albedo, g -- would
     * tint the coat; two interfaces in a row mean an infinitely thin gap.) */
    LayeredLayer *base = &mat.layers[1];
    base->kind = LAYERED_LAYER_KIND_DIFFUSE;
    base->albedo.value[0] = 0.8f;
    base->albedo.value[1] = 0.3f;
    base->albedo.value[2] = 0.1f;

    /* 3. Validate once, when the material is created, to get a readable error: on failure
     *    LayeredError says which layer and field are wrong. The hot calls below check the
     *    material again (without building a message) and return the same status. */
    LayeredError err;
    if (layered_validate(&mat, &err) != LAYERED_STATUS_OK) {
        fprintf(stderr, "invalid material: layer %d: %s\n", (int)err.layer, err.message);
        return 1;
    }

    /* 4. Directions live in the local shading frame: z is the shading normal, x the tangent.
     *    wi points towards the light, wo towards the viewer, both away from the surface; they
     *    need not be normalised. The shading point (uv, position, frame) is only forwarded to
     *    texture callbacks, so NULL is fine for an untextured material. */
    const float wi[3] = {0.5f, 0.0f, 0.866f};  /* light 30 degrees from the normal */
    const float wo[3] = {-0.3f, 0.2f, 0.93f}; /* viewer near the mirror direction */

    /* eval: f(wi, wo) WITHOUT the cosine. It is a one-path Monte Carlo estimate: unbiased,
     * noisy, and deterministic for a given seed. Renderers pass a different seed per call (a hash
     * of pixel, sample, bounce); layered_eval_ex averages several paths and reports the error. */
    float f[3];
    if (check(layered_eval(&mat, NULL, wi, wo, 1, f), "layered_eval")) return 1;
    printf("eval   f(wi, wo)          = (%.4f, %.4f, %.4f)  [1 path]\n", f[0], f[1], f[2]);

    LayeredEvalStats stats;
    if (check(layered_eval_ex(&mat, NULL, wi, wo, 2, 4096, f, &stats), "layered_eval_ex")) return 1;
    printf("eval   f(wi, wo)          = (%.4f, %.4f, %.4f)  [%u paths, std error %.4f]\n", f[0],
           f[1], f[2], stats.paths, stats.std_error[0]);

    /* sample: continue a path arriving from wi. `weight` = f |cos wo| / p is the factor to
     * multiply the path throughput by; `pdf` is the density to use in MIS weights; neither
     * REFLECTION nor TRANSMISSION in flags means the walk inside the layers was absorbed (the
     * path ends; CAP_HIT may still be set). */
    LayeredSample s;
    if (check(layered_sample(&mat, NULL, wi, 3, &s), "layered_sample")) return 1;
    if (!(s.flags & (LAYERED_SAMPLE_REFLECTION | LAYERED_SAMPLE_TRANSMISSION))) {
        printf("sample absorbed\n");
    } else {
        printf("sample wo = (%.4f, %.4f, %.4f)  weight = (%.4f, %.4f, %.4f)  pdf = %.4f  %s\n",
               s.wo[0], s.wo[1], s.wo[2], s.weight[0], s.weight[1], s.weight[2], s.pdf,
               (s.flags & LAYERED_SAMPLE_REFLECTION) ? "reflection" : "transmission");
    }

    /* pdf: the density (per solid angle) with which layered_sample would pick wo from wi. For
     * light samples the path tracer combines it with the light's density (power heuristic). */
    float pdf;
    if (check(layered_pdf(&mat, NULL, wi, wo, 4, &pdf), "layered_pdf")) return 1;
    printf("pdf    p(wo | wi)         = %.4f\n", pdf);

    /* A back-side query (the viewer below the surface) is not an error: f is simply 0. */
    const float below[3] = {0.0f, 0.0f, -1.0f};
    if (check(layered_eval(&mat, NULL, wi, below, 5, f), "layered_eval")) return 1;
    printf("eval   back side          = (%.4f, %.4f, %.4f)\n", f[0], f[1], f[2]);

    /* In a renderer: each call above checks the material and resolves it (its textures) at the
     * point again. A LayeredBsdf does that once per hit; its queries give the same numbers.
     * Make one per thread and resolve it at every hit. */
    LayeredBsdf *bsdf = layered_bsdf_new();
    if (!bsdf) return 1;
    int failed = check(layered_bsdf_resolve(bsdf, &mat, NULL), "layered_bsdf_resolve") ||
                 check(layered_bsdf_eval(bsdf, wi, wo, 1, f), "layered_bsdf_eval") ||
                 check(layered_bsdf_pdf(bsdf, wi, wo, 4, &pdf), "layered_bsdf_pdf");
    if (!failed)
        printf("bsdf   f(wi, wo), p(wo|wi) = (%.4f, %.4f, %.4f), %.4f  [resolved once: as above]\n",
               f[0], f[1], f[2], pdf);
    layered_bsdf_free(bsdf);
    return failed;
}
