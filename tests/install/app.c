/* A renderer's first use of the installed library, built by tests/install.rs from outside the
 * repository with the README's command lines (gcc, g++, pkg-config) and with CMake's
 * find_package(layered); valid C99 and C++11. Prints the versions and one BSDF value. */
#include <layered.h>
#include <stdio.h>

int main(void) {
    if (layered_abi_version() != LAYERED_ABI_VERSION) {
        fprintf(stderr, "liblayered ABI %u, this program was built for %u\n",
                (unsigned)layered_abi_version(), (unsigned)LAYERED_ABI_VERSION);
        return 1;
    }
    static const char json[] = "{\"layers\": ["
                               "{\"interface\": \"dielectric\", \"ior\": 1.5, \"alpha\": 0.1},"
                               "{\"interface\": \"diffuse\", \"albedo\": 0.8}]}";
    static LayeredMaterial m;
    LayeredError e;
    if (layered_material_from_json(json, sizeof json - 1, NULL, &m, &e) != LAYERED_STATUS_OK) {
        fprintf(stderr, "material: %s\n", e.message);
        return 1;
    }
    /* A constant the way C programmers write one: texture 0 is "no texture". */
    const LayeredParam albedo = {{0.5f, 0.6f, 0.7f}, 0};
    m.layers[1].albedo = albedo;
    const float wi[3] = {0.0f, 0.3f, 1.0f}, wo[3] = {0.3f, 0.0f, 1.0f}, u[3] = {0.2f, 0.7f, 0.9f};
    float f[3];
    LayeredSample s;
    if (layered_eval_ex(&m, NULL, wi, wo, 1, 256, f, NULL) != LAYERED_STATUS_OK ||
        layered_sample_ex(&m, NULL, wi, 7, u, &s) != LAYERED_STATUS_OK) {
        fprintf(stderr, "a call failed\n");
        return 1;
    }
    unsigned v = layered_version();
    printf("liblayered %u.%u.%u abi %u f %.4f %.4f %.4f\n", v >> 16, (v >> 8) & 0xff, v & 0xff,
           (unsigned)layered_abi_version(), f[0], f[1], f[2]);
    return f[0] > 0.0f && f[2] > f[0] ? 0 : 1;
}
