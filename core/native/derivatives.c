/* Lagrange finite-difference derivatives on the actual sample times (core/motion/differentiation.py
 * documents the method; this is its compiled form, the same operations in the same order, with
 * no fused multiply-add, so the numbers are those of the numpy formulation to the last bit).
 *
 * Sample i's derivatives come from the polynomial through the m (<= 5) nearest samples: the
 * stencil starts at s_i = clip(i - m / 2, 0, N - m) and i is its node c = i - s_i. */
#include <stdint.h>

#pragma GCC optimize("fp-contract=off")

#define MAX_POINTS 5

/* Weights L_k'(0) and L_k''(0) of the Lagrange basis at node c for offsets x[m] from the
 * evaluation point (x[c] = 0, the others distinct): for k != c, L_k(xi) = xi prod_{j != k, c}
 * (xi - x_j) / (x_k prod_{j != k, c} (x_k - x_j)); node c's weights make each set sum to 0. */
static void node_weights(const double *x, int m, int c, double *first, double *second) {
    double s1 = 0.0, s2 = 0.0;
    int seen = 0;
    for (int k = 0; k < m; k++) {
        if (k == c) continue;
        double p0 = 1.0, p1 = 0.0, den = x[k];
        for (int j = 0; j < m; j++) {
            if (j == c || j == k) continue;
            double n0 = -x[j] * p0, n1 = p0 - x[j] * p1;
            p0 = n0, p1 = n1;
            den *= x[k] - x[j];
        }
        first[k] = p0 / den;
        second[k] = 2.0 * p1 / den;
        s1 = seen ? s1 + first[k] : first[k];
        s2 = seen ? s2 + second[k] : second[k];
        seen = 1;
    }
    first[c] = -s1;
    second[c] = -s2;
}

/* Rows [lo, hi) of d1 = dy/dt and d2 = d2y/dt2 (either may be NULL) of y (N, ncol) at the
 * times t (N,) s, strictly increasing, N >= 2; d1, d2 (N, ncol). */
int64_t tipover_differentiate(int64_t lo, int64_t hi, int64_t N, int64_t ncol, const double *t, const double *y,
                              double *d1, double *d2) {
    int m = N < MAX_POINTS ? (int)N : MAX_POINTS, h = m / 2;
    double x[MAX_POINTS], w1[MAX_POINTS], w2[MAX_POINTS];
    for (int64_t i = lo; i < hi; i++) {
        int64_t s = i - h < 0 ? 0 : (i - h > N - m ? N - m : i - h);
        int c = (int)(i - s);
        for (int k = 0; k < m; k++) x[k] = t[s + k] - t[i];
        node_weights(x, m, c, w1, w2);
        for (int64_t j = 0; j < ncol; j++) {
            const double *yj = y + s * ncol + j;
            double a1 = 0.0, a2 = 0.0;
            for (int k = 0; k < m; k++) a1 = a1 + w1[k] * yj[k * ncol], a2 = a2 + w2[k] * yj[k * ncol];
            if (d1) d1[i * ncol + j] = a1;
            if (d2) d2[i * ncol + j] = a2;
        }
    }
    return 0;
}
