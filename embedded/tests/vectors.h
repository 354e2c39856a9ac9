/*
 * vectors.h -- a tiny reader for the reference vectors (tests/vectors, CSV files) and a tolerance check.
 *
 * Test code only: it uses <stdio.h> and <stdlib.h>, which the core never does.
 * File format (written by embedded/tools/gen_vectors.py): lines starting with '#' are comments; the
 * first other line names the columns; every following line is one row of numbers (%.17g, "nan",
 * "inf" allowed), comma separated.
 */
#ifndef PT_TEST_VECTORS_H
#define PT_TEST_VECTORS_H

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define VT_MAX_COLS 160
#define VT_NAME_LEN 48
#define VT_LINE_LEN 8192
#ifndef VT_PRINT_MAX
#define VT_PRINT_MAX 5
#endif

/*
 * A table holds a window of a file's rows, [row0, row0 + nrow), each ncol doubles wide: the whole file
 * (vt_load: the small tables, a case per row) or one group of rows at a time (vt_open + vt_next_group: the
 * long step files), so that memory follows the longest group and not the file's length (the Cortex-M4F model
 * has 16 MB for heap and stack: a whole str_steps.csv of 12 000 rows does not fit). Rows keep their index in
 * the file: vt_at(t, r, c) takes the file's row r, which must lie in the window.
 */
typedef struct vt_table {
    int ncol;                            /* number of columns */
    char name[VT_MAX_COLS][VT_NAME_LEN]; /* column names, length ncol */
    long row0;                           /* file index of the window's first row */
    long nrow;                           /* number of rows in the window */
    long cap;                            /* rows allocated in data */
    double *data;                        /* (nrow + a row read ahead) * ncol values, row-major */
    FILE *fp;                            /* open while vt_next_group has rows to read */
    int ahead;                           /* vt_next_group: the row after the window is read (at data[nrow]) */
    char path[512];                      /* file it came from, for messages */
} vt_table;

/* Room for row index `need` in t->data; 0 (with a message) when the heap refuses. */
static int vt_reserve(vt_table *t, long need)
{
    double *d;
    long cap = t->cap ? t->cap : 64;
    if (need < t->cap) return 1;
    while (cap <= need) cap *= 2;
    d = (double *)realloc(t->data, (size_t)cap * (size_t)t->ncol * sizeof(double));
    if (d == NULL) {
        fprintf(stderr, "%s: out of memory for %ld rows of %d columns\n", t->path, cap, t->ncol);
        return 0;
    }
    t->data = d;
    t->cap = cap;
    return 1;
}

/* Read the next data row of t->fp into dst (ncol values): 1, 0 at the end of the file, -1 on a bad row. */
static int vt_read_row(vt_table *t, double *dst, long row)
{
    char line[VT_LINE_LEN];
    while (fgets(line, sizeof line, t->fp) != NULL) {
        char *p = line, *end;
        int c;
        if (line[0] == '#' || line[0] == '\n' || line[0] == '\r') continue;
        for (c = 0; c < t->ncol; ++c) {
            double v = strtod(p, &end);
            if (end == p) {
                fprintf(stderr, "%s: row %ld column %d is not a number\n", t->path, row + 1, c);
                return -1;
            }
            dst[c] = v;
            p = end;
            if (*p == ',') ++p;
        }
        return 1;
    }
    return 0;
}

static void vt_free(vt_table *t)
{
    if (t->fp != NULL) fclose(t->fp);
    t->fp = NULL;
    free(t->data);
    t->data = NULL;
    t->nrow = t->cap = 0;
}

/* Open dir/file and read its header; no rows yet (vt_next_group reads them). 0 with a message on error. */
static int vt_open(vt_table *t, const char *dir, const char *file)
{
    char line[VT_LINE_LEN];
    memset(t, 0, sizeof *t);
    snprintf(t->path, sizeof t->path, "%s/%s", dir, file);
    t->fp = fopen(t->path, "r");
    if (t->fp == NULL) {
        fprintf(stderr, "cannot open %s (run: make -C embedded vectors? they are committed)\n", t->path);
        return 0;
    }
    while (fgets(line, sizeof line, t->fp) != NULL) {
        char *tok;
        if (line[0] == '#' || line[0] == '\n' || line[0] == '\r') continue;
        for (tok = strtok(line, ",\r\n"); tok != NULL; tok = strtok(NULL, ",\r\n")) {
            if (t->ncol == VT_MAX_COLS) {
                fprintf(stderr, "%s: more than VT_MAX_COLS = %d columns\n", t->path, VT_MAX_COLS);
                vt_free(t);
                return 0;
            }
            strncpy(t->name[t->ncol], tok, VT_NAME_LEN - 1);
            t->ncol++;
        }
        return t->ncol > 0 && vt_reserve(t, 0);
    }
    fprintf(stderr, "%s: no header line\n", t->path);
    vt_free(t);
    return 0;
}

static int vt_col(const vt_table *t, const char *name)
{
    int c;
    for (c = 0; c < t->ncol; ++c)
        if (strcmp(t->name[c], name) == 0) return c;
    fprintf(stderr, "%s: no column %s\n", t->path, name);
    exit(2);
}

/*
 * The next group of rows: the consecutive rows with the same value of column `key` (the step files' "case").
 * Replaces the window; returns its row count, 0 after the last group, -1 on error (message printed).
 */
static long vt_next_group(vt_table *t, const char *key)
{
    int kc = vt_col(t, key), got;
    double first;
    t->row0 += t->nrow;
    if (t->ahead) { /* the row read past the previous group becomes this group's first */
        memmove(t->data, t->data + t->nrow * t->ncol, (size_t)t->ncol * sizeof(double));
        t->ahead = 0;
    } else {
        got = t->fp != NULL ? vt_read_row(t, t->data, t->row0) : 0;
        if (got <= 0) {
            t->nrow = 0;
            return got;
        }
    }
    t->nrow = 1;
    first = t->data[kc];
    for (;;) {
        if (!vt_reserve(t, t->nrow)) return -1;
        got = vt_read_row(t, t->data + t->nrow * t->ncol, t->row0 + t->nrow);
        if (got < 0) return -1;
        if (got == 0) { /* end of file: this group is the last */
            fclose(t->fp);
            t->fp = NULL;
            break;
        }
        if (t->data[t->nrow * t->ncol + kc] != first) {
            t->ahead = 1;
            break;
        }
        t->nrow++;
    }
    return t->nrow;
}

/* The whole of dir/file in memory (the small tables). 1 when it has a header and at least one row. */
static int vt_load(vt_table *t, const char *dir, const char *file)
{
    int got;
    if (!vt_open(t, dir, file)) return 0;
    for (;;) {
        got = vt_reserve(t, t->nrow) ? vt_read_row(t, t->data + t->nrow * t->ncol, t->nrow) : -1;
        if (got < 0) {
            vt_free(t);
            return 0;
        }
        if (got == 0) break;
        t->nrow++;
    }
    fclose(t->fp);
    t->fp = NULL;
    return t->nrow > 0;
}

static double vt_at(const vt_table *t, long row, int col)
{
    if (row < t->row0 || row >= t->row0 + t->nrow) {
        fprintf(stderr, "%s: row %ld is outside the rows read (%ld to %ld)\n", t->path, row, t->row0,
                t->row0 + t->nrow - 1);
        exit(2);
    }
    return t->data[(row - t->row0) * t->ncol + col];
}
/* Value of the named column in a row. */
static double vt_get(const vt_table *t, long row, const char *name) { return vt_at(t, row, vt_col(t, name)); }

/*
 * Tolerance: |c - p| <= rel * max(|p|, floor). rel is 1e-9 in the double build and 1e-4 in the float
 * build (the tolerances); floor is the column's natural scale, so that values that pass near
 * zero are judged against the size of the quantity and not against zero. Both NaN counts as a match;
 * +-inf must match exactly.
 */
typedef struct vt_stats {
    double max_abs;  /* largest |c - p| seen */
    double max_rel;  /* largest |c - p| / max(|p|, floor) seen */
    long n;          /* comparisons made */
    long failed;     /* comparisons outside the tolerance */
} vt_stats;

static int vt_close(vt_stats *s, double rel, double c, double p, double floor, const char *what, long row)
{
    double d, scale;
    s->n++;
    if (isnan(p) && isnan(c)) return 1;
    if (isinf(p) || isinf(c)) {
        if (c == p) return 1; /* exact: both the same infinity */
        d = INFINITY;
    } else {
        d = fabs(c - p);
    }
    scale = fabs(p) > floor ? fabs(p) : floor;
    if (d > s->max_abs) s->max_abs = d;
    if (d / scale > s->max_rel) s->max_rel = d / scale;
    if (!(d <= rel * scale)) {
        if (s->failed < VT_PRINT_MAX)
            fprintf(stderr, "  MISMATCH %s row %ld: C %.17g vs Python %.17g (|d| = %.3g, tol %.3g)\n", what, row, c,
                    p, d, rel * scale);
        s->failed++;
        return 0;
    }
    return 1;
}

#endif
