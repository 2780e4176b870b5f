/* The host's stratified samples (`Qmc` in c_examples/pathtracer/pt.h). For every pixel tried,
 * every pair a path draws (k < 8) and every m <= 12, the first 2^m samples put exactly one
 * point in each elementary box of 2^m boxes (every shape 2^a x 2^(m-a)); a pair's order is
 * independent of the pixel position's (correlation of the first coordinates over 4096 samples
 * within 5 sigma of 0); a fixed sample is uniform over pixels (the mean over 10^5 pixels within
 * 5 sigma of 1/2) and depends on the image seed. Exit status 1 with a message on the first
 * failure. */
#include <stdio.h>

#include "pt.h"

enum { PAIRS = 8, M = 12, N = 1 << M };
static float pts[N][PAIRS][2];
static int cnt[N];

int main(void) {
    for (uint64_t seed = 1; seed <= 3; seed++) {
        for (uint64_t px = 0; px < 20; px++) {
            for (int i = 0; i < N; i++) {
                Qmc q = qmc_for(seed, px, (uint32_t)i);
                for (int k = 0; k < PAIRS; k++) {
                    qmc_2d(&q, &pts[i][k][0], &pts[i][k][1]);
                    for (int c = 0; c < 2; c++) {
                        float u = pts[i][k][c];
                        if (!(u >= 0.0f && u < 1.0f)) {
                            printf("seed %d pixel %d sample %d pair %d: %g outside [0, 1)\n",
                                   (int)seed, (int)px, i, k, u);
                            return 1;
                        }
                    }
                }
            }
            for (int k = 0; k < PAIRS; k++) {
                for (int m = 0; m <= M; m++) {
                    int n = 1 << m;
                    for (int a = 0; a <= m; a++) {
                        int nx = 1 << a, ny = 1 << (m - a);
                        for (int c = 0; c < n; c++) cnt[c] = 0;
                        for (int i = 0; i < n; i++)
                            cnt[(int)(pts[i][k][1] * ny) * nx + (int)(pts[i][k][0] * nx)]++;
                        for (int c = 0; c < n; c++) {
                            if (cnt[c] != 1) {
                                printf("seed %d pixel %d pair %d: the first %d samples put %d in "
                                       "box %d of %d x %d\n", (int)seed, (int)px, k, n, cnt[c],
                                       c, nx, ny);
                                return 1;
                            }
                        }
                    }
                }
                if (k == 0) continue;
                double sxy = 0;
                for (int i = 0; i < N; i++) sxy += (pts[i][0][0] - 0.5) * (pts[i][k][0] - 0.5);
                double corr = sxy / N * 12.0;
                if (fabs(corr) > 5.0 / sqrt((double)N)) {
                    printf("seed %d pixel %d: pair %d follows the pixel position (correlation %g)\n",
                           (int)seed, (int)px, k, corr);
                    return 1;
                }
            }
        }
    }
    const int npx = 100000;
    for (uint32_t i = 0; i < 64; i += 9) {
        double sum[PAIRS][2] = {{0}}, same = 0;
        for (int px = 0; px < npx; px++) {
            Qmc q = qmc_for(7, (uint64_t)px, i), r = qmc_for(8, (uint64_t)px, i);
            for (int k = 0; k < PAIRS; k++) {
                float u, v, x, y;
                qmc_2d(&q, &u, &v);
                qmc_2d(&r, &x, &y);
                sum[k][0] += u;
                sum[k][1] += v;
                same += (u == x && v == y);
            }
        }
        double tol = 5.0 * sqrt(1.0 / 12.0 / npx);
        for (int k = 0; k < PAIRS; k++) {
            for (int c = 0; c < 2; c++) {
                if (fabs(sum[k][c] / npx - 0.5) > tol) {
                    printf("sample %u pair %d coordinate %d: mean %g over %d pixels, not 0.5 +- %g\n",
                           i, k, c, sum[k][c] / npx, npx, tol);
                    return 1;
                }
            }
        }
        if (same > 0.01 * npx * PAIRS) {
            printf("sample %u: seeds 7 and 8 agree at %g of %d pairs\n", i, same, npx * PAIRS);
            return 1;
        }
    }
    printf("Qmc: %d pairs stratified at every power of two up to %d, uniform over pixels\n", PAIRS,
           N);
    return 0;
}
