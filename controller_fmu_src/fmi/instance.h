/* FMI-independent instance handling shared by both shells (as cosimulation.c of the Reference
   FMUs): allocation and the instance name, the Logger the model reports through (categories,
   messages formatted), call-state masks, the FMU state (get/set/free/serialize/deserialize).
   The shells keep only the FMI spelling. */
#ifndef THROW_INSTANCE_H
#define THROW_INSTANCE_H

#include <stddef.h>

#include "config.h"
#include "logger.h"

typedef void (*LogMessageFn)(void *shell, Status status, const char *category,
                             const char *message);

/* logger.h's Logger: where the messages of an instance go. */
struct Logger {
    char *instanceName;
    LogMessageFn logMessage;
    void *shell;                  /* the shell's callbacks, passed back to logMessage */
    int logCategories[LOG_N_CATEGORIES];
};

typedef struct {
    Logger log;
    ModelData d;                  /* the model's data: all of the FMU state */
} ModelInstance;

extern const char *const log_category_names[LOG_N_CATEGORIES];

/* A zeroed block of `size` bytes (>= sizeof(ModelInstance); the ModelInstance first, the
   shell's own data after it) with the instance name copied, logging categories set and the
   model at its start values; NULL when out of memory. */
ModelInstance *instance_new(size_t size, const char *instanceName, int loggingOn,
                            LogMessageFn logMessage, void *shell);
void instance_free(ModelInstance *comp);

/* model_log of the instance's Logger. */
void instance_log(ModelInstance *comp, Status status, LogCategory category, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;
/* The message of a non-OK status an API function returns: logged even when its category is off. */
void instance_log_returned(ModelInstance *comp, Status status, LogCategory category,
                           const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;

/* 1 if the instance is in one of the states of `mask`; else logs "Illegal call sequence". */
int instance_allowed(ModelInstance *comp, const char *function, int mask);
/* setDebugLogging: all categories (nCategories = 0) or the named ones; an unknown name is a
   warning. `function` names the API function in messages. */
Status instance_set_debug_logging(ModelInstance *comp, int loggingOn, size_t nCategories,
                                  const char *const categories[], const char *function);

/* FMU state: a tagged copy of ModelData (callbacks, names and logging flags stay with the
   instance), checked field by field before it is used. Serialized, a state is the same bytes, so
   it can be restored in another instance of this build. `fn` names the API function. */
size_t instance_state_size(void);
Status instance_state_get(ModelInstance *comp, void **state, const char *fn);
Status instance_state_set(ModelInstance *comp, const void *state, const char *fn);
void instance_state_free(void **state);
Status instance_state_serialize(ModelInstance *comp, const void *state, unsigned char *buf,
                                size_t size, const char *fn);
Status instance_state_deserialize(ModelInstance *comp, const unsigned char *buf, size_t size,
                                  void **state, const char *fn);

#endif
