/* The maths functions of the C library that are not compiler builtins, as the FMU's C calls them:
   lm_sin(x) etc., never sin(x). fabs and isfinite/isnan are builtins (no call, no symbol) and
   are used as they are.

   A build that links libm says so with -DTHROW_LIBM_LINKED (tools/build_fmu.py and
   CMakeLists.txt pass it together with -lm): then lm_sin is sin, a direct call, and the library
   names libm (NEEDED). A build that does not say so (fmpy.build.build_platform_binary and any
   other tool that builds from sources/buildDescription.xml: fmpy's CMake project links none of
   the declared libraries) on Linux with glibc calls them through function pointers that
   libm_load() resolves at instantiation with dlopen("libm.so.6", RTLD_NOW) and dlsym: the
   library then has no undefined maths symbol and loads with dlopen(RTLD_NOW) in a host that has
   not loaded libm (the FMU Compliance Checker, a plain C importer). They are the same functions
   of the same libm, so the results are the same bit for bit; function pointers also keep the
   compiler from merging sin and cos into sincos. (dlopen is in glibc's libc from 2.34 on; an
   older glibc needs -ldl as well.) Elsewhere (Windows, macOS, musl) the maths is in the C
   runtime itself and the calls are direct. */
#ifndef THROW_LIBM_H
#define THROW_LIBM_H

#include <math.h>

#if !defined(THROW_LIBM_LINKED) && defined(__linux__) && defined(__GLIBC__)
#define THROW_LIBM_RUNTIME 1
#else
#define THROW_LIBM_RUNTIME 0
#endif

/* NULL when the maths functions can be called; else why not (a message for the logger). Once
   per process (the first call resolves, thread-safe); fmi2Instantiate and
   fmi3InstantiateCoSimulation call it and return NULL when it fails. */
const char *libm_load(void);

#if THROW_LIBM_RUNTIME

/* The shared object the functions come from (a macro, so that a test can name one that does not
   exist and see instantiation fail). */
#ifndef THROW_LIBM_SONAME
#define THROW_LIBM_SONAME "libm.so.6"
#endif

typedef struct {
    double (*acos)(double);
    double (*atan2)(double, double);
    double (*cbrt)(double);
    double (*ceil)(double);
    double (*cos)(double);
    double (*exp)(double);
    double (*expm1)(double);
    double (*floor)(double);
    double (*fmax)(double, double);
    double (*fmin)(double, double);
    double (*hypot)(double, double);
    double (*log)(double);
    double (*pow)(double, double);
    double (*sin)(double);
    double (*sqrt)(double);
} LibmFunctions;

extern LibmFunctions libm_fn
#if defined(__GNUC__)
    __attribute__((visibility("hidden")))
#endif
    ;

#define lm_acos(x) (libm_fn.acos(x))
#define lm_atan2(y, x) (libm_fn.atan2((y), (x)))
#define lm_cbrt(x) (libm_fn.cbrt(x))
#define lm_ceil(x) (libm_fn.ceil(x))
#define lm_cos(x) (libm_fn.cos(x))
#define lm_exp(x) (libm_fn.exp(x))
#define lm_expm1(x) (libm_fn.expm1(x))
#define lm_floor(x) (libm_fn.floor(x))
#define lm_fmax(x, y) (libm_fn.fmax((x), (y)))
#define lm_fmin(x, y) (libm_fn.fmin((x), (y)))
#define lm_hypot(x, y) (libm_fn.hypot((x), (y)))
#define lm_log(x) (libm_fn.log(x))
#define lm_pow(x, y) (libm_fn.pow((x), (y)))
#define lm_sin(x) (libm_fn.sin(x))
#define lm_sqrt(x) (libm_fn.sqrt(x))

#else

#define lm_acos(x) acos(x)
#define lm_atan2(y, x) atan2((y), (x))
#define lm_cbrt(x) cbrt(x)
#define lm_ceil(x) ceil(x)
#define lm_cos(x) cos(x)
#define lm_exp(x) exp(x)
#define lm_expm1(x) expm1(x)
#define lm_floor(x) floor(x)
#define lm_fmax(x, y) fmax((x), (y))
#define lm_fmin(x, y) fmin((x), (y))
#define lm_hypot(x, y) hypot((x), (y))
#define lm_log(x) log(x)
#define lm_pow(x, y) pow((x), (y))
#define lm_sin(x) sin(x)
#define lm_sqrt(x) sqrt(x)

#endif

#endif
