#include "instance.h"

#include <ctype.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "model.h"
#include "model_state.h"

const char *const log_category_names[LOG_N_CATEGORIES] = {
    "logEvents", "logStatusWarning", "logStatusError", "logAll"
};

ModelInstance *instance_new(size_t size, const char *instanceName, int loggingOn,
                            LogMessageFn logMessage, void *shell) {
    ModelInstance *comp = (ModelInstance *)calloc(1, size);
    if (!comp)
        return NULL;
    comp->log.instanceName = (char *)malloc(strlen(instanceName) + 1);
    if (!comp->log.instanceName) {
        free(comp);
        return NULL;
    }
    strcpy(comp->log.instanceName, instanceName);
    comp->log.logMessage = logMessage;
    comp->log.shell = shell;
    for (int i = 0; i < LOG_N_CATEGORIES; i++)
        comp->log.logCategories[i] = loggingOn ? 1 : 0;
    model_set_defaults(&comp->d);
    return comp;
}

void instance_free(ModelInstance *comp) {
    if (!comp)
        return;
    for (size_t i = 0; i < comp->held.n; i++)
        free(comp->held.items[i]);
    free(comp->held.items);
    free(comp->log.instanceName);
    free(comp);
}

int instance_name_ok(const char *name) {
    if (!name)
        return 0;
    for (const char *p = name; *p; p++) {
        if (!isspace((unsigned char)*p))
            return 1;
    }
    return 0;
}

static void vlog(Logger *log, Status status, LogCategory category, int force, const char *fmt,
                 va_list args) {
    char msg[1024];
    if (!log || !log->logMessage)
        return;
    const int enabled = log->logCategories[category] || log->logCategories[LOG_ALL];
    if (!force && status < StatusError && !enabled)
        return;
    vsnprintf(msg, sizeof msg, fmt, args);
    for (char *p = msg; *p; p++) {
        if (*p == '%')
            *p = '#'; /* importers may treat the message as a format */
    }
    log->logMessage(log->shell, status, log_category_names[category], msg);
}

void model_log(Logger *log, Status status, LogCategory category, const char *fmt, ...) {
    va_list args;
    va_start(args, fmt);
    vlog(log, status, category, 0, fmt, args);
    va_end(args);
}

void instance_log(ModelInstance *comp, Status status, LogCategory category, const char *fmt, ...) {
    va_list args;
    va_start(args, fmt);
    vlog(&comp->log, status, category, 0, fmt, args);
    va_end(args);
}

void instance_log_returned(ModelInstance *comp, Status status, LogCategory category,
                           const char *fmt, ...) {
    va_list args;
    va_start(args, fmt);
    vlog(&comp->log, status, category, 1, fmt, args);
    va_end(args);
}

int instance_allowed(ModelInstance *comp, const char *function, int mask) {
    if (!comp)
        return 0;
    if (!(comp->d.state & mask)) {
        instance_log(comp, StatusError, LOG_ERROR,
                     "%s: Illegal call sequence (not allowed in the current state)", function);
        return 0;
    }
    return 1;
}

/* Sets the category of that name; 0 if there is none. */
static int set_category(ModelInstance *comp, const char *name, int on) {
    for (int i = 0; i < LOG_N_CATEGORIES; i++) {
        if (name && strcmp(name, log_category_names[i]) == 0) {
            comp->log.logCategories[i] = on;
            return 1;
        }
    }
    return 0;
}

Status instance_set_debug_logging(ModelInstance *comp, int loggingOn, size_t nCategories,
                                  const char *const categories[], const char *function) {
    const int on = loggingOn ? 1 : 0;
    Status status = StatusOK;
    if (nCategories == 0) {
        for (int i = 0; i < LOG_N_CATEGORIES; i++)
            comp->log.logCategories[i] = on;
        return StatusOK;
    }
    if (!categories) {
        instance_log(comp, StatusError, LOG_ERROR,
                     "%s with categories == NULL is not supported by this FMU", function);
        return StatusError;
    }
    for (size_t k = 0; k < nCategories; k++) {
        if (set_category(comp, categories[k], on))
            continue;
        instance_log_returned(comp, StatusWarning, LOG_WARNING, "%s: unknown log category '%s'",
                              function, categories[k] ? categories[k] : "(null)");
        status = StatusWarning;
    }
    return status;
}

/* ---- FMU state ------------------------------------------------------------------------------ */
typedef struct {
    uint32_t magic, size;
    ModelData d;
} Snapshot;

#define SNAPSHOT_MAGIC 0x54435332u /* "TCS2": with the communication time and 64-bit counters */

static int snapshot_ok(const Snapshot *s) {
    return s && s->magic == SNAPSHOT_MAGIC && s->size == sizeof(ModelData);
}

/* The position of state among the instance's states, or -1: found by its address alone, so a
   pointer that is not one of them is never read. */
static long held_index(const ModelInstance *comp, const void *state) {
    for (size_t i = 0; state && i < comp->held.n; i++) {
        if (comp->held.items[i] == state)
            return (long)i;
    }
    return -1;
}

/* The state if the instance holds it; else logs why it is refused and returns NULL. */
static Snapshot *held_state(ModelInstance *comp, const void *state, const char *fn) {
    const long i = held_index(comp, state);
    if (i >= 0)
        return (Snapshot *)comp->held.items[i];
    instance_log(comp, StatusError, LOG_ERROR,
                 "%s: %s", fn, state ? "not an FMU state of this instance (another instance's, "
                 "or one already freed); states are used through the instance that made them"
                 : "FMU state is NULL");
    return NULL;
}

/* A new state block, held by the instance; NULL (logged) at INSTANCE_MAX_STATES or out of
   memory. */
static Snapshot *held_new(ModelInstance *comp, const char *fn) {
    HeldStates *h = &comp->held;
    if (h->n >= INSTANCE_MAX_STATES) {
        instance_log(comp, StatusError, LOG_ERROR,
                     "%s: the instance already holds %d FMU states, the most it keeps; free "
                     "states it no longer needs first", fn, INSTANCE_MAX_STATES);
        return NULL;
    }
    if (h->n == h->cap) {
        const size_t cap = h->cap ? 2 * h->cap : 8;
        void **items = (void **)realloc(h->items, cap * sizeof *items);
        if (!items) {
            instance_log(comp, StatusError, LOG_ERROR, "%s: out of memory", fn);
            return NULL;
        }
        h->items = items;
        h->cap = cap;
    }
    Snapshot *s = (Snapshot *)calloc(1, sizeof *s);
    if (!s) {
        instance_log(comp, StatusError, LOG_ERROR, "%s: out of memory", fn);
        return NULL;
    }
    h->items[h->n++] = s;
    return s;
}

/* *state, one of the instance's, or a new one when *state is NULL. */
static Snapshot *target_state(ModelInstance *comp, void **state, const char *fn) {
    Snapshot *s = *state ? held_state(comp, *state, fn) : held_new(comp, fn);
    if (s)
        *state = s;
    return s;
}

Status instance_state_size_of(ModelInstance *comp, const void *state, size_t *size,
                              const char *fn) {
    if (!held_state(comp, state, fn))
        return StatusError;
    *size = sizeof(Snapshot);
    return StatusOK;
}

Status instance_state_get(ModelInstance *comp, void **state, const char *fn) {
    Snapshot *s = target_state(comp, state, fn);
    if (!s)
        return StatusError;
    s->magic = SNAPSHOT_MAGIC;
    s->size = (uint32_t)sizeof(ModelData);
    s->d = comp->d;
    return StatusOK;
}

/* A state whose fields contradict each other is refused, naming the field (an edited window
   length would make doStep scan without end, an edited instance state lock the instance). */
static int consistent(ModelInstance *comp, const ModelData *d, const char *fn) {
    char msg[400];
    if (!model_state_problem(d, msg, sizeof msg))
        return 1;
    instance_log(comp, StatusError, LOG_ERROR,
                 "%s: the FMU state is inconsistent, %s; state refused, the instance is unchanged",
                 fn, msg);
    return 0;
}

Status instance_state_set(ModelInstance *comp, const void *state, const char *fn) {
    const Snapshot *s = held_state(comp, state, fn);
    if (!s)
        return StatusError;
    if (!snapshot_ok(s)) {
        instance_log(comp, StatusError, LOG_ERROR, "%s: not an FMU state of this FMU", fn);
        return StatusError;
    }
    if (!consistent(comp, &s->d, fn))
        return StatusError;
    comp->d = s->d;
    return StatusOK;
}

Status instance_state_free(ModelInstance *comp, void **state, const char *fn) {
    if (!state || !*state)
        return StatusOK;
    const long i = held_index(comp, *state);
    if (i < 0) {
        held_state(comp, *state, fn);
        return StatusError;
    }
    HeldStates *h = &comp->held;
    free(h->items[i]);
    h->items[i] = h->items[--h->n];
    *state = NULL;
    return StatusOK;
}

Status instance_state_serialize(ModelInstance *comp, const void *state, unsigned char *buf,
                                size_t size, const char *fn) {
    const Snapshot *s = held_state(comp, state, fn);
    if (!s)
        return StatusError;
    if (!snapshot_ok(s) || !buf || size < sizeof(Snapshot)) {
        instance_log(comp, StatusError, LOG_ERROR,
                     "%s: invalid FMU state or buffer smaller than %lu bytes", fn,
                     (unsigned long)sizeof(Snapshot));
        return StatusError;
    }
    memcpy(buf, s, sizeof *s);
    return StatusOK;
}

Status instance_state_deserialize(ModelInstance *comp, const unsigned char *buf, size_t size,
                                  void **state, const char *fn) {
    Snapshot tmp;
    if (!buf || !state || size != sizeof(Snapshot)) {
        instance_log(comp, StatusError, LOG_ERROR, "%s: expected %lu bytes, got %lu", fn,
                     (unsigned long)sizeof(Snapshot), (unsigned long)size);
        return StatusError;
    }
    memcpy(&tmp, buf, sizeof tmp);
    if (!snapshot_ok(&tmp)) {
        instance_log(comp, StatusError, LOG_ERROR,
                     "%s: data is not a serialized state of this FMU build", fn);
        return StatusError;
    }
    if (!consistent(comp, &tmp.d, fn))
        return StatusError;
    Snapshot *s = target_state(comp, state, fn);
    if (!s)
        return StatusError;
    *s = tmp;
    return StatusOK;
}
