/* How the model reports: every message of the model goes through model_log to a Logger, which
   the instance implements (fmi/instance.c: the instance name, the host's callback, the enabled
   categories). The model knows nothing else of the instance. */
#ifndef THROW_LOGGER_H
#define THROW_LOGGER_H

#include "status.h"

typedef struct Logger Logger;

/* Formatted before it goes to the host (no '%' is left in it). Errors are always passed on,
   other categories when enabled (setDebugLogging / loggingOn). A NULL logger logs nothing. */
void model_log(Logger *log, Status status, LogCategory category, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;

#endif
