/* libm_load of maths/libm.h: the maths functions resolved once, when the library is not linked
   with libm; nothing to do when it is. */
#include "libm.h"

#include <stddef.h>

#if THROW_LIBM_RUNTIME

#include <dlfcn.h>
#include <pthread.h>
#include <stdio.h>
#include <string.h>

LibmFunctions libm_fn;

static pthread_once_t once = PTHREAD_ONCE_INIT;
static void *handle;
static char why[256];                 /* empty: resolved */

/* dlsym's void * as a function pointer: copied byte for byte (ISO C has no conversion between
   object and function pointers; POSIX guarantees that they have the same representation). */
#define RESOLVE(name)                                                                      \
    do {                                                                                   \
        void *p = dlsym(handle, #name);                                                    \
        if (!p) {                                                                          \
            snprintf(why, sizeof why, "the maths function %s is not in %s", #name,          \
                     THROW_LIBM_SONAME);                                                   \
            return;                                                                        \
        }                                                                                  \
        memcpy(&fn.name, &p, sizeof fn.name);                                              \
    } while (0)

static void resolve(void) {
    LibmFunctions fn;
    handle = dlopen(THROW_LIBM_SONAME, RTLD_NOW | RTLD_LOCAL);
    if (!handle) {
        const char *e = dlerror();
        snprintf(why, sizeof why, "cannot load the C maths library %s: %s", THROW_LIBM_SONAME,
                 e ? e : "dlopen failed");
        return;
    }
    RESOLVE(acos);
    RESOLVE(atan2);
    RESOLVE(cbrt);
    RESOLVE(ceil);
    RESOLVE(cos);
    RESOLVE(exp);
    RESOLVE(expm1);
    RESOLVE(floor);
    RESOLVE(fmax);
    RESOLVE(fmin);
    RESOLVE(hypot);
    RESOLVE(log);
    RESOLVE(pow);
    RESOLVE(sin);
    RESOLVE(sqrt);
    libm_fn = fn;                      /* all or nothing */
}

const char *libm_load(void) {
    if (pthread_once(&once, resolve) != 0)
        return "cannot resolve the C maths library (pthread_once failed)";
    return why[0] ? why : NULL;
}

#if defined(__GNUC__)
/* The library's reference to libm is given back when the FMU's binary is unloaded. */
__attribute__((destructor)) static void libm_unload(void) {
    if (handle)
        dlclose(handle);
}
#endif

#else

const char *libm_load(void) {
    return NULL;
}

#endif
