// caller.cpp: proves include/layered.h is usable from C++ (cbindgen's cpp_compat): the header
// compiles as C++17 with -Wall -Wextra -Werror -pedantic, the extern "C" linkage resolves
// against liblayered.a, and a small RAII wrapper around the descriptor works.
//
//   make -C c_examples/cpp run
#include <array>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>

#include "layered.h"

namespace {

// A value type owning one descriptor; construction validates.
class Material {
public:
    Material() { layered_material_init(&m_); }

    Material &dielectric(float ior, float alpha) {
        LayeredLayer &l = push(LAYERED_LAYER_KIND_DIELECTRIC);
        l.ior.value[0] = ior;
        l.alpha_u.value[0] = l.alpha_v.value[0] = alpha;
        return *this;
    }
    Material &medium(float thickness, std::array<float, 3> sigma_t, std::array<float, 3> albedo,
                     float g) {
        LayeredLayer &l = push(LAYERED_LAYER_KIND_MEDIUM);
        l.thickness.value[0] = thickness;
        for (int c = 0; c < 3; ++c) {
            l.sigma_t.value[c] = sigma_t[c];
            l.albedo.value[c] = albedo[c];
        }
        l.g.value[0] = g;
        return *this;
    }
    Material &conductor(std::array<float, 3> eta, std::array<float, 3> k, float alpha) {
        LayeredLayer &l = push(LAYERED_LAYER_KIND_CONDUCTOR);
        for (int c = 0; c < 3; ++c) {
            l.eta.value[c] = eta[c];
            l.k.value[c] = k[c];
        }
        l.alpha_u.value[0] = l.alpha_v.value[0] = alpha;
        return *this;
    }
    void validate() const {
        LayeredError e{};
        if (layered_validate(&m_, &e) != LAYERED_STATUS_OK)
            throw std::runtime_error(std::string("invalid material: ") + e.message);
    }
    std::array<float, 3> eval(const float wi[3], const float wo[3], std::uint64_t seed,
                              std::uint32_t paths) const {
        std::array<float, 3> f{};
        LayeredStatus st = layered_eval_ex(&m_, nullptr, wi, wo, seed, paths, f.data(), nullptr);
        if (st != LAYERED_STATUS_OK) throw std::runtime_error(layered_status_str(st));
        return f;
    }
    LayeredSample sample(const float wi[3], std::uint64_t seed) const {
        LayeredSample s{};
        LayeredStatus st = layered_sample(&m_, nullptr, wi, seed, &s);
        if (st != LAYERED_STATUS_OK) throw std::runtime_error(layered_status_str(st));
        return s;
    }
    float pdf(const float wi[3], const float wo[3]) const {
        float p = 0.0f;
        LayeredStatus st = layered_pdf(&m_, nullptr, wi, wo, 0, &p);
        if (st != LAYERED_STATUS_OK) throw std::runtime_error(layered_status_str(st));
        return p;
    }

private:
    LayeredLayer &push(std::uint32_t kind) {
        if (m_.num_layers >= LAYERED_MAX_LAYERS) throw std::length_error("too many layers");
        LayeredLayer &l = m_.layers[m_.num_layers++];
        l.kind = kind;
        return l;
    }
    LayeredMaterial m_;
};

}  // namespace

int main() {
    try {
        if (layered_abi_version() != LAYERED_ABI_VERSION)
            throw std::runtime_error("liblayered ABI " + std::to_string(layered_abi_version()) +
                                     ", built for " + std::to_string(LAYERED_ABI_VERSION));
        std::printf("liblayered %u.%u.%u from C++\n", layered_version() >> 16,
                    (layered_version() >> 8) & 0xff, layered_version() & 0xff);
        Material gold_lacquer;
        gold_lacquer.dielectric(1.5f, 0.05f)
            .medium(0.5f, {0.2f, 1.0f, 3.0f}, {0.0f, 0.0f, 0.0f}, 0.0f)
            .conductor({0.143f, 0.374f, 1.442f}, {3.983f, 2.385f, 1.603f}, 0.1f);
        gold_lacquer.validate();

        const float wi[3] = {0.3f, 0.0f, 0.95f}, wo[3] = {-0.3f, 0.0f, 0.95f};
        auto f = gold_lacquer.eval(wi, wo, 7, 1024);
        std::printf("eval   f = (%.4f, %.4f, %.4f)\n", f[0], f[1], f[2]);
        LayeredSample s = gold_lacquer.sample(wi, 8);
        std::printf("sample flags %u, weight (%.4f, %.4f, %.4f), pdf %.4f\n", s.flags,
                    s.weight[0], s.weight[1], s.weight[2], s.pdf);
        std::printf("pdf    p = %.4f\n", gold_lacquer.pdf(wi, wo));
        for (float c : f)
            if (!std::isfinite(c) || c < 0.0f) throw std::runtime_error("bad eval value");

        // Invalid input is reported, not thrown through the C boundary.
        Material bad;
        bad.dielectric(-1.0f, 0.1f);
        try {
            bad.validate();
            std::printf("error: a negative IOR was accepted\n");
            return 1;
        } catch (const std::runtime_error &e) {
            std::printf("rejected as expected: %s\n", e.what());
        }
    } catch (const std::exception &e) {
        std::fprintf(stderr, "error: %s\n", e.what());
        return 1;
    }
    return 0;
}
