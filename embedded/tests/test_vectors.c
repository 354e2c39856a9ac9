/*
 * test_vectors.c -- the vector reader (vectors.h) on a step file longer than the target's heap holds whole.
 *
 * Usage: test_vectors DIR FILE COPIES. DIR/FILE is COPIES copies of a step file one after another, the case
 * numbers of copy k shifted by k x (cases per copy) (the `vectors-long` rule of the Makefile writes one from
 * tests/vectors/str_steps.csv). The reader goes through it one case at a time (vt_next_group), and this
 * checks what a test replaying it relies on: every row read once, in order, each group one case, the cases
 * of every copy holding the same numbers as the first copy's (a sum of each case's values), and the memory
 * the reader holds bounded by the longest case, not by the file; and the whole-file reader (vt_load) either
 * reads the same or refuses with a message. Exit status 0 only when all of that holds.
 * Cortex-M4F under QEMU (`make -C embedded check-m4`): 16 MB of PSRAM for heap and stack, where the whole of
 * a three-copy str_steps.csv (12 000 rows of 144 doubles, 14 MB) does not fit.
 */
#include "vectors.h"

#define MAX_CASES 1024

int main(int argc, char **argv)
{
    static double sums[MAX_CASES]; /* each case's sum of its values (but its number) */
    vt_table t;
    long n, rows = 0, groups = 0, longest = 0, max_cap = 0, per_copy, r;
    vt_stats same = {0, 0, 0, 0};
    int copies, kc, c, failures = 0;
    if (argc != 4 || (copies = atoi(argv[3])) < 1) {
        fprintf(stderr, "usage: test_vectors DIR FILE COPIES (COPIES >= 1)\n");
        return 2;
    }
    if (!vt_open(&t, argv[1], argv[2])) return 1;
    kc = vt_col(&t, "case");
    while ((n = vt_next_group(&t, "case")) > 0) {
        double id = vt_get(&t, t.row0, "case"), sum = 0.0;
        if (t.row0 != rows) {
            fprintf(stderr, "  group %ld starts at row %ld, %ld rows read before it\n", groups, t.row0, rows);
            failures++;
        }
        for (r = t.row0; r < t.row0 + n; ++r) {
            if (vt_at(&t, r, kc) != id) {
                fprintf(stderr, "  row %ld: case %g in the group of case %g\n", r, vt_at(&t, r, kc), id);
                failures++;
            }
            for (c = 0; c < t.ncol; ++c) {
                double v = vt_at(&t, r, c);
                if (c != kc && isfinite(v)) sum += v;
            }
        }
        if (groups == MAX_CASES) {
            fprintf(stderr, "  more than %d cases\n", MAX_CASES);
            vt_free(&t);
            return 1;
        }
        sums[groups] = sum;
        rows += n;
        groups++;
        if (n > longest) longest = n;
        if (t.cap > max_cap) max_cap = t.cap;
    }
    vt_free(&t);
    if (n < 0) return 1;
    per_copy = groups / copies;
    if (per_copy == 0 || groups != (long)copies * per_copy || rows % copies != 0) {
        fprintf(stderr, "  %ld cases in %ld rows: not %d copies\n", groups, rows, copies);
        failures++;
    }
    for (r = per_copy; r < groups && per_copy > 0; ++r) /* exactly: the same numbers summed in the same order */
        if (!vt_close(&same, 0.0, sums[r], sums[r % per_copy], 1.0, "the sum of a case's values", r)) failures++;
    {   /* the whole-file reader on the same file: the same rows when the heap holds them, else a refusal (the
           reader before the streaming one went on past a failed realloc and replayed garbage) */
        vt_table w;
        long g = 0, r0 = 0;
        if (vt_load(&w, argv[1], argv[2])) {
            for (r = 0; r <= w.nrow; ++r) {
                double sum = 0.0;
                if (r < w.nrow && vt_at(&w, r, kc) == vt_at(&w, r0, kc)) continue;
                for (; r0 < r; ++r0)
                    for (c = 0; c < w.ncol; ++c)
                        if (c != kc && isfinite(vt_at(&w, r0, c))) sum += vt_at(&w, r0, c);
                if (g >= groups || !vt_close(&same, 0.0, sum, sums[g], 1.0, "a case read whole", g)) failures++;
                g++;
            }
            printf("test_vectors: the whole file fits (%ld rows) and reads the same\n", w.nrow);
            if (g != groups) failures++;
        } else {
            printf("test_vectors: the whole file does not fit: vt_load refused it\n");
        }
        vt_free(&w);
    }
    /* the window: the longest case and the row read past it, rounded up to a power of two */
    if (max_cap > 2 * (longest + 1)) {
        fprintf(stderr, "  the reader held %ld rows for cases of at most %ld\n", max_cap, longest);
        failures++;
    }
    printf("test_vectors: %s: %ld rows, %ld cases (%d copies), one case at a time: at most %ld rows (%ld B) held\n",
           argv[2], rows, groups, copies, max_cap, max_cap * (long)t.ncol * (long)sizeof(double));
    if (failures) {
        printf("test_vectors: FAILED (%d)\n", failures);
        return 1;
    }
    printf("test_vectors: ok\n");
    return 0;
}
