/* One control sample's exchange with the controller FMU in one call (cosim.controller_fmu's lean
 * sampler, the master's hot loop): the FMU's own four functions in the order of docs/design.md
 * section 1 -- setReal of the inputs, doStep(t, Ts), getReal(tau1, tau2[, release_delay]),
 * getBoolean(release) -- called through the pointers the master looked up in the loaded FMU,
 * every one of them whatever the others returned (as the four Python calls did), and the worst
 * status returned. From Python each ctypes call costs more than the controller's sample itself;
 * this makes one of four. Not part of the FMU: it calls the FMU's exported FMI functions only.
 *
 * The types are those of the FMI 2.0 and 3.0 headers on the platforms the FMU is built for
 * (fmi2Component/fmi3Instance: void *, value references: unsigned int / uint32_t, fmi2Boolean:
 * int, fmi3Boolean: bool, statuses: int enums). Built by cosim.exchange with the C compiler.
 */
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#if defined(_WIN32)
#define EXCHANGE_EXPORT __declspec(dllexport)
#else
#define EXCHANGE_EXPORT __attribute__((visibility("default")))
#endif

typedef int (*set_real2_t)(void *, const unsigned int *, size_t, const double *);
typedef int (*do_step2_t)(void *, double, double, int);
typedef int (*get_real2_t)(void *, const unsigned int *, size_t, double *);
typedef int (*get_bool2_t)(void *, const unsigned int *, size_t, int *);

typedef int (*set_real3_t)(void *, const uint32_t *, size_t, const double *, size_t);
typedef int (*do_step3_t)(void *, double, double, bool, bool *, bool *, bool *, double *);
typedef int (*get_real3_t)(void *, const uint32_t *, size_t, double *, size_t);
typedef int (*get_bool3_t)(void *, const uint32_t *, size_t, bool *, size_t);

/* What one sample needs besides its time and inputs; filled by the master (ctypes.Structure of
 * the same layout in cosim/exchange.py). */
typedef void (*fmi_function_t)(void);

typedef struct {
    void *component;
    fmi_function_t set_real, do_step, get_real, get_bool;    /* the FMU's functions */
    const unsigned int *vr_in;   /* the inputs' value references (4, or 5 with the link input) */
    size_t n_in;
    double *u;                   /* n_in values */
    double h;                    /* the communication step, Ts */
    const unsigned int *vr_tau;  /* tau1, tau2[, release_delay] */
    size_t n_tau;
    double *tau;
    const unsigned int *vr_rel;  /* release */
    void *rel;                   /* one fmi2Boolean (int) or fmi3Boolean (bool) */
    bool *step_out;              /* FMI 3: doStep's three flags */
    double *step_time;           /* FMI 3: doStep's lastSuccessfulTime */
} exchange_t;

static int worst(int a, int b) { return a > b ? a : b; }

EXCHANGE_EXPORT int exchange_fmi2(const exchange_t *x, double t, double y0, double y1, double y2,
                                  double y3, double link)
{
    int s;
    x->u[0] = y0; x->u[1] = y1; x->u[2] = y2; x->u[3] = y3;
    if (x->n_in == 5) x->u[4] = link;
    s = ((set_real2_t)x->set_real)(x->component, x->vr_in, x->n_in, x->u);
    s = worst(s, ((do_step2_t)x->do_step)(x->component, t, x->h, 1));
    s = worst(s, ((get_real2_t)x->get_real)(x->component, x->vr_tau, x->n_tau, x->tau));
    return worst(s, ((get_bool2_t)x->get_bool)(x->component, x->vr_rel, 1, (int *)x->rel));
}

EXCHANGE_EXPORT int exchange_fmi3(const exchange_t *x, double t, double y0, double y1, double y2,
                                  double y3, double link)
{
    int s;
    x->u[0] = y0; x->u[1] = y1; x->u[2] = y2; x->u[3] = y3;
    if (x->n_in == 5) x->u[4] = link;
    s = ((set_real3_t)x->set_real)(x->component, x->vr_in, x->n_in, x->u, x->n_in);
    s = worst(s, ((do_step3_t)x->do_step)(x->component, t, x->h, true, &x->step_out[0], &x->step_out[1],
                                         &x->step_out[2], x->step_time));
    s = worst(s, ((get_real3_t)x->get_real)(x->component, x->vr_tau, x->n_tau, x->tau, x->n_tau));
    return worst(s, ((get_bool3_t)x->get_bool)(x->component, x->vr_rel, 1, (bool *)x->rel, 1));
}
