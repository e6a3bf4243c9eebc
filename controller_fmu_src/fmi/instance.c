#include "instance.h"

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
    free(comp->log.instanceName);
    free(comp);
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

size_t instance_state_size(void) {
    return sizeof(Snapshot);
}

Status instance_state_get(ModelInstance *comp, void **state, const char *fn) {
    Snapshot *s = (Snapshot *)*state;
    if (!s) {
        s = (Snapshot *)calloc(1, sizeof *s);
        if (!s) {
            instance_log(comp, StatusError, LOG_ERROR, "%s: out of memory", fn);
            return StatusError;
        }
        *state = s;
    }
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
    const Snapshot *s = (const Snapshot *)state;
    if (!snapshot_ok(s)) {
        instance_log(comp, StatusError, LOG_ERROR, "%s: not an FMU state of this FMU", fn);
        return StatusError;
    }
    if (!consistent(comp, &s->d, fn))
        return StatusError;
    comp->d = s->d;
    return StatusOK;
}

void instance_state_free(void **state) {
    if (!state)
        return;
    free(*state);
    *state = NULL;
}

Status instance_state_serialize(ModelInstance *comp, const void *state, unsigned char *buf,
                                size_t size, const char *fn) {
    const Snapshot *s = (const Snapshot *)state;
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
    Snapshot *s = (Snapshot *)*state;
    if (!s) {
        s = (Snapshot *)malloc(sizeof *s);
        if (!s) {
            instance_log(comp, StatusError, LOG_ERROR, "%s: out of memory", fn);
            return StatusError;
        }
        *state = s;
    }
    *s = tmp;
    return StatusOK;
}
