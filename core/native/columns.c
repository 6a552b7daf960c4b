/* Per-column reductions of a sample array in one pass (numpy reduces a narrow C-ordered (N, n)
 * array along its rows column by column, touching every cache line once per column). */
#include <stdint.h>

/* lo[j] = min_k x[k, j], hi[j] = max_k x[k, j] over the rows k of x (N, n), N >= 1 (NaN: the
 * comparisons are false, so a NaN is never the min or the max). */
int64_t tipover_column_extremes(int64_t N, int64_t n, const double *x, double *lo, double *hi) {
    for (int64_t j = 0; j < n; j++) lo[j] = hi[j] = x[j];
    for (int64_t k = 1; k < N; k++) {
        const double *row = x + k * n;
        for (int64_t j = 0; j < n; j++) {
            double v = row[j];
            lo[j] = v < lo[j] ? v : lo[j];
            hi[j] = v > hi[j] ? v : hi[j];
        }
    }
    return 0;
}
