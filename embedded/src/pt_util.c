/*
 * pt_util.c -- the version and the status names.
 *
 * Part of the C99 core of pneutune (include/pneutune.h: the API and the rules; src/pt_internal.h: the
 * helpers the core's files share). Every numerical routine here mirrors one in pneutune.control (the
 * Python reference) operation for operation, so that the double build reproduces it to rounding: the
 * order of additions and the comparisons are copied, not "improved". Comments cite the paper's equations.
 */
#include "pneutune.h"
#include "pt_internal.h"

long pt_version(void)
{
    return PT_VERSION_NUMBER;
}

const char *pt_status_name(pt_status s)
{
    switch (s) {
    case PT_OK: return "PT_OK";
    case PT_ERR_ARG: return "PT_ERR_ARG";
    case PT_ERR_SINGULAR: return "PT_ERR_SINGULAR";
    case PT_ERR_DEGREE: return "PT_ERR_DEGREE";
    case PT_ERR_DESIGN: return "PT_ERR_DESIGN";
    }
    return "PT_UNKNOWN";
}
