/* Image output (PNG through stb_image_write, PFM by hand) and PFM input for --reference. */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <stb/stb_image_write.h>

#include "pt.h"

/* PFM: "PF\n<w> <h>\n-1.0\n" then little-endian float RGB rows, bottom row first. */
int write_pfm(const char *path, int w, int h, const float *rgb, char *err, size_t errlen) {
    FILE *f = fopen(path, "wb");
    if (!f) {
        snprintf(err, errlen, "%s: cannot create: %s", path, strerror(errno));
        return -1;
    }
    fprintf(f, "PF\n%d %d\n-1.0\n", w, h);
    int ok = 1;
    for (int y = h - 1; y >= 0 && ok; y--) {
        for (int x = 0; x < 3 * w && ok; x++) {
            float v = rgb[(size_t)y * 3 * w + x];
            unsigned char b[4];
            uint32_t u;
            memcpy(&u, &v, 4);
            for (int k = 0; k < 4; k++) b[k] = (unsigned char)(u >> (8 * k));
            ok = fwrite(b, 1, 4, f) == 4;
        }
    }
    if (fclose(f) != 0) ok = 0;
    if (!ok) {
        snprintf(err, errlen, "%s: write error", path);
        return -1;
    }
    return 0;
}

int read_pfm(const char *path, int *w, int *h, float **rgb, char *err, size_t errlen) {
    size_t len;
    char *data = read_file(path, &len, err, errlen);
    if (!data) return -1;
    char type[3] = {0};
    int ww = 0, hh = 0, consumed = 0;
    double scale = 0;
    if (len < 2 || data[0] != 'P' || (data[1] != 'F' && data[1] != 'f')) {
        free(data);
        snprintf(err, errlen, "%s: not a PFM file", path);
        return -1;
    }
    type[0] = data[0];
    type[1] = data[1];
    if (sscanf(data + 2, "%d %d %lf%n", &ww, &hh, &scale, &consumed) != 3 || ww <= 0 || hh <= 0 ||
        ww > 65536 || hh > 65536 || scale == 0 || !isfinite(scale)) {
        free(data);
        snprintf(err, errlen, "%s: bad PFM header", path);
        return -1;
    }
    size_t off = 2 + (size_t)consumed + 1; /* one whitespace byte after the scale */
    int ch = type[1] == 'F' ? 3 : 1;
    size_t need = (size_t)ww * hh * ch * 4;
    if (off > len || len - off < need) {
        free(data);
        snprintf(err, errlen, "%s: truncated PFM (%dx%d)", path, ww, hh);
        return -1;
    }
    float *out = malloc((size_t)ww * hh * 3 * sizeof(float));
    if (!out) {
        free(data);
        snprintf(err, errlen, "out of memory");
        return -1;
    }
    const unsigned char *p = (const unsigned char *)data + off;
    int big = scale > 0;
    for (int y = 0; y < hh; y++)
        for (int x = 0; x < ww; x++)
            for (int c = 0; c < 3; c++) {
                size_t i = (((size_t)y * ww + x) * ch + (ch == 3 ? c : 0)) * 4;
                uint32_t u = big ? ((uint32_t)p[i] << 24 | (uint32_t)p[i + 1] << 16 |
                                    (uint32_t)p[i + 2] << 8 | p[i + 3])
                                 : ((uint32_t)p[i + 3] << 24 | (uint32_t)p[i + 2] << 16 |
                                    (uint32_t)p[i + 1] << 8 | p[i]);
                float v;
                memcpy(&v, &u, 4);
                out[((size_t)(hh - 1 - y) * ww + x) * 3 + c] = v;
            }
    free(data);
    *w = ww;
    *h = hh;
    *rgb = out;
    return 0;
}

static unsigned char to_srgb8(float v) {
    if (!(v > 0.0f)) return 0;
    if (v >= 1.0f) return 255;
    float s = v <= 0.0031308f ? 12.92f * v : 1.055f * powf(v, 1.0f / 2.4f) - 0.055f;
    return (unsigned char)(s * 255.0f + 0.5f);
}

int write_png(const char *path, int w, int h, const float *rgb, float exposure, char *err,
              size_t errlen) {
    unsigned char *px = malloc((size_t)w * h * 3);
    if (!px) {
        snprintf(err, errlen, "out of memory");
        return -1;
    }
    float k = powf(2.0f, exposure);
    for (size_t i = 0; i < (size_t)w * h * 3; i++) px[i] = to_srgb8(rgb[i] * k);
    int ok = stbi_write_png(path, w, h, 3, px, w * 3);
    free(px);
    if (!ok) {
        snprintf(err, errlen, "%s: cannot write PNG", path);
        return -1;
    }
    return 0;
}
