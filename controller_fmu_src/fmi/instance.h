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

/* An instance holds at most this many FMU states at a time (16 kB each): a host that gets a
   state at every step and never frees one is told so, instead of exhausting the memory. */
#define INSTANCE_MAX_STATES 1024

/* The FMU states an instance has handed out and not yet taken back (FreeFMUstate), each a
   block of its own; fmi2FreeInstance / fmi3FreeInstance frees those still held. */
typedef struct {
    void **items;
    size_t n, cap;                /* cap grows by doubling up to INSTANCE_MAX_STATES */
} HeldStates;

typedef struct {
    Logger log;
    ModelData d;                  /* the model's data: all of the FMU state */
    HeldStates held;              /* its FMU states (not part of one) */
} ModelInstance;

extern const char *const log_category_names[LOG_N_CATEGORIES];

/* A zeroed block of `size` bytes (>= sizeof(ModelInstance); the ModelInstance first, the
   shell's own data after it) with the instance name copied, logging categories set and the
   model at its start values; NULL when out of memory. */
ModelInstance *instance_new(size_t size, const char *instanceName, int loggingOn,
                            LogMessageFn logMessage, void *shell);
/* Frees the instance and every FMU state it still holds (FMI: freeInstance frees all the memory
   the FMU's functions allocated). A state cannot outlive its instance: every function that takes
   a state also takes the instance, which no longer exists. */
void instance_free(ModelInstance *comp);
/* 1 if name can name an instance: not NULL, at least one character that is not white space. */
int instance_name_ok(const char *name);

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
   instance), checked field by field before it is used. A state belongs to the instance that
   handed it out (get or deserialize) and is used, overwritten, serialized and freed only through
   it: a pointer the instance does not hold (another instance's state, a freed one, garbage) is
   refused with an error before it is read. Serialized, a state is the same bytes, so it can be
   restored in another instance of this build. `fn` names the API function. */
/* The serialized size of a state this instance holds. */
Status instance_state_size_of(ModelInstance *comp, const void *state, size_t *size,
                              const char *fn);
/* *state NULL: a new state (at most INSTANCE_MAX_STATES held); else one of the instance's,
   overwritten. */
Status instance_state_get(ModelInstance *comp, void **state, const char *fn);
Status instance_state_set(ModelInstance *comp, const void *state, const char *fn);
/* Frees *state and sets it to NULL; state or *state NULL: nothing to do. */
Status instance_state_free(ModelInstance *comp, void **state, const char *fn);
Status instance_state_serialize(ModelInstance *comp, const void *state, unsigned char *buf,
                                size_t size, const char *fn);
Status instance_state_deserialize(ModelInstance *comp, const unsigned char *buf, size_t size,
                                  void **state, const char *fn);

#endif
