/*
 * The vendored DAQP core (fmus/vendor/daqp: MIT licence, see LICENSE.daqp in the FMU's
 * sources) compiled as one translation unit of MtapsMpc.
 *
 * fmus/build.py compiles every FMU with the project's strict warnings as errors
 * (-Wconversion, -Wshadow, -Wpedantic, ...). DAQP is a well-kept upstream library that is not
 * written to them; rather than edit it, its files are included here with those extra warnings
 * off for this file only, so the vendored sources stay byte-identical to upstream and
 * model.c keeps the full set. Only this file lists them, so each is compiled once.
 */
#if defined(__GNUC__)
#pragma GCC diagnostic ignored "-Wconversion"
#pragma GCC diagnostic ignored "-Wshadow"
#pragma GCC diagnostic ignored "-Wsign-compare"
#pragma GCC diagnostic ignored "-Wunused-parameter"
#pragma GCC diagnostic ignored "-Wunused-variable"
#pragma GCC diagnostic ignored "-Wunused-but-set-variable"
#pragma GCC diagnostic ignored "-Wpedantic"
#pragma GCC diagnostic ignored "-Wfloat-conversion"
#endif

#include "daqp.c"
#include "auxiliary.c"
#include "factorization.c"
