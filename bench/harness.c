/*
 * Native FMI 2.0 host for bench/fmu_step.py: dlopens an FMU binary and times
 * (fmi2SetReal inputs, fmi2DoStep, fmi2GetReal + fmi2GetInteger outputs).
 * usage: harness LIB GUID STEPS NIN IN_VR... NOUT OUT_VR... NINT INT_VR...
 *                [H NPR (VR VALUE)... NPI (VR VALUE)...]
 * the optional tail gives the step size (default 1e-3 s) and Real and Integer parameters set
 * before initialization ends (the positioner's matrices, nx and sample_time).
 * prints: ns_per_step checksum steps_with_a_nonzero_first_integer_output (faults)
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    va_list args;
    (void)env, (void)category;
    va_start(args, message);
    fprintf(stderr, "[%s %d] ", name, (int)status);
    vfprintf(stderr, message, args);
    fprintf(stderr, "\n");
    va_end(args);
}

#define LOAD(name) name##TYPE *name = (name##TYPE *)dlsym(lib, #name); if (!name) return 3

int main(int argc, char **argv) {
    void *lib;
    fmi2Component c;
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    long steps, k, faults = 0;
    int a = 1, nin, nout, nint, j;
    fmi2ValueReference vin[64], vout[64], vint[64];
    fmi2Real in[64], out[64];
    fmi2Integer iout[64];
    double checksum = 0.0, ns, h = 1e-3;
    long npr = 0, npi = 0, p;
    fmi2ValueReference *vpr = NULL, *vpi = NULL;
    fmi2Real *pr = NULL;
    fmi2Integer *pi = NULL;
    struct timespec t0, t1;
    if (argc < 6) return 2;
    lib = dlopen(argv[a++], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 3; }
    {
        const char *guid = argv[a++];
        LOAD(fmi2Instantiate); LOAD(fmi2SetupExperiment); LOAD(fmi2EnterInitializationMode);
        LOAD(fmi2ExitInitializationMode); LOAD(fmi2SetReal); LOAD(fmi2GetReal);
        LOAD(fmi2GetInteger); LOAD(fmi2DoStep); LOAD(fmi2Terminate); LOAD(fmi2FreeInstance);
        LOAD(fmi2SetInteger);
        steps = atol(argv[a++]);
        nin = atoi(argv[a++]);
        for (j = 0; j < nin; ++j) vin[j] = (fmi2ValueReference)atoi(argv[a++]);
        nout = atoi(argv[a++]);
        for (j = 0; j < nout; ++j) vout[j] = (fmi2ValueReference)atoi(argv[a++]);
        nint = atoi(argv[a++]);
        for (j = 0; j < nint; ++j) vint[j] = (fmi2ValueReference)atoi(argv[a++]);
        if (nin > 64 || nout > 64 || nint > 64) return 2;
        if (a < argc) {
            h = atof(argv[a++]);
            npr = atol(argv[a++]);
            vpr = malloc(sizeof *vpr * (size_t)(npr + 1));
            pr = malloc(sizeof *pr * (size_t)(npr + 1));
            if (!vpr || !pr) return 8;
            for (p = 0; p < npr; ++p) {
                vpr[p] = (fmi2ValueReference)atol(argv[a++]);
                pr[p] = atof(argv[a++]);
            }
            npi = atol(argv[a++]);
            vpi = malloc(sizeof *vpi * (size_t)(npi + 1));
            pi = malloc(sizeof *pi * (size_t)(npi + 1));
            if (!vpi || !pi) return 8;
            for (p = 0; p < npi; ++p) {
                vpi[p] = (fmi2ValueReference)atol(argv[a++]);
                pi[p] = (fmi2Integer)atol(argv[a++]);
            }
        }        c = fmi2Instantiate("bench", fmi2CoSimulation, guid, "", &cb, fmi2False, fmi2False);
        if (!c) return 4;
        if (fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK) return 5;
        if (npr > 0 && fmi2SetReal(c, vpr, (size_t)npr, pr) != fmi2OK) return 9;
        if (npi > 0 && fmi2SetInteger(c, vpi, (size_t)npi, pi) != fmi2OK) return 9;
        if (fmi2EnterInitializationMode(c) != fmi2OK || fmi2ExitInitializationMode(c) != fmi2OK) return 6;
        clock_gettime(CLOCK_MONOTONIC, &t0);
        for (k = 0; k < steps; ++k) {
            const double t = (double)k * h;
            for (j = 0; j < nin; ++j) in[j] = 0.01 * (double)((k + j) % 37) - 0.18;
            if (nin > 0) in[nin - 1] = 1.2; /* the last input is the hoist length */
            if (nin > 0) fmi2SetReal(c, vin, (size_t)nin, in);
            if (fmi2DoStep(c, t, h, fmi2True) != fmi2OK) return 7;
            fmi2GetReal(c, vout, (size_t)nout, out);
            if (nint) fmi2GetInteger(c, vint, (size_t)nint, iout);
            if (nint && iout[0] != 0) ++faults;
            checksum += out[0];
        }
        clock_gettime(CLOCK_MONOTONIC, &t1);
        ns = ((double)(t1.tv_sec - t0.tv_sec) * 1e9 + (double)(t1.tv_nsec - t0.tv_nsec)) / (double)steps;
        printf("%.3f %.17g %ld\n", ns, checksum, faults);
        fmi2Terminate(c);
        fmi2FreeInstance(c);
        free(vpr), free(pr), free(vpi), free(pi);
    }
    return 0;
}
